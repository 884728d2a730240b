"""``rarl-safe replay FILE [--out DIR] [--map OSM] [--calibration sim|real]``: a recording
through the risk estimator, the context recogniser and the shield (docs/replay.md)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rarl_safe.commands._arguments import existing_file, non_negative_int
from rarl_safe.commands._out import add_force_argument, check_out, mark


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "replay",
        help="replay a recorded scene (CommonRoad XML, NGSIM CSV, INTERACTION CSV + map) "
             "through the risk estimator and the shield",
        description="Detect the format of FILE, compute every vehicle's risk posterior, ask "
        "the shield what it would have done had each human been shielded, score the context "
        "recogniser against labels derived from the recorded motion, and write replay.json, "
        "report.md and PNG plots to --out.")
    parser.add_argument("file", type=existing_file, help="the recording")
    parser.add_argument("--out", type=Path, default=Path("runs") / "replay",
                        help="output folder (default runs/replay)")
    parser.add_argument("--map", type=existing_file, default=None, dest="map_path",
                        help="Lanelet2 .osm map of an INTERACTION track file")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="risk estimator seed (default 0)")
    parser.add_argument("--risk-statistic", choices=("mean", "upper_quantile"),
                        default="upper_quantile",
                        help="posterior statistic the shield takes (default upper_quantile)")
    parser.add_argument("--record", action="store_true",
                        help="also write every step's vehicle states, risk and the shield's "
                             "verdicts to OUT/recording.npz for 'rarl-safe render'")
    parser.add_argument("--calibration", choices=("sim", "real"), default="real",
                        help="risk levels: 'real' (default), the ensemble through the monotone "
                             "map fitted on real recordings; 'sim', the SUMO calibration as is")
    parser.add_argument("--units", type=_units, default=None, metavar="QUANTITY=UNIT[,...]",
                        help="units of a file that are not its format's, e.g. "
                             "length=m,speed=m/s,accel=m/s2 for an NGSIM-format export in SI; "
                             "quantities length, speed, accel; units m ft cm km, m/s ft/s km/h "
                             "mph, m/s2 ft/s2 (docs/replay.md)")
    add_force_argument(parser)
    parser.set_defaults(handler=_run)


def _units(text: str) -> dict[str, str]:
    from scenarios.replay.table import parse_units

    try:
        return parse_units(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _run(args: argparse.Namespace) -> int:
    from rarl_safe.replay import ReplayConfig, run_replay

    cfg = ReplayConfig(seed=args.seed, risk_statistic=args.risk_statistic,
                       calibration=args.calibration)
    ours = check_out(args.out, "replay", force=args.force)  # a bad recording creates nothing
    summary = run_replay(args.file, args.out, args.map_path, cfg, units=args.units,
                         record=args.record)
    if ours:
        mark(args.out, "replay")
    keys = ("vehicles", "steps", "intervention_rate", "risk_mean", "barrier_violations")
    print(json.dumps({k: summary[k] for k in keys}))
    ctx = summary["context"]
    if ctx.get("samples"):
        print(f"context accuracy {ctx['accuracy']:.3f} on {ctx['samples']} vehicle-steps")
    print(f"wrote {args.out / 'replay.json'}, report.md and plots"
          + (f", {args.out / 'recording.npz'}" if args.record else ""))
    return 0

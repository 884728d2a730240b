"""``rarl-safe shield``: drive a scenario's controlled vehicles with a controller, every
proposal passing through the risk posterior and the shield; report what happened
(docs/tutorial_shield.md)."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path
from typing import Any

DEFAULT_STEPS = 1200


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    from scenarios import DEMAND_LEVELS, list_scenarios

    p = subparsers.add_parser(
        "shield",
        help="shield an existing controller in a SUMO scenario and report collisions, "
             "throughput and interventions",
        description=__doc__,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--scenario", required=True, choices=list_scenarios())
    p.add_argument("--demand", default="medium", choices=DEMAND_LEVELS)
    p.add_argument("--controller", required=True, metavar="NAME",
                   help="sumo (SUMO's Krauss + LC2013, aggressive), idm (IDM + MOBIL), random, "
                        "careless (mostly full throttle), or a Python callable "
                        "module:function with signature fn(scene, rng) -> accel | "
                        "(accel, lane_change) (docs/tutorial_shield.md)")
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS,
                   help="simulation steps of 0.1 s")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-shield", action="store_true",
                   help="also run the same seed without the shield and report it under "
                        "'unshielded'")
    p.add_argument("--av-share", type=float, default=0.3,
                   help="share of the vehicles that the controller drives (0: the human-only "
                        "reference, no controlled vehicle)")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default runs/shield/SCENARIO__DEMAND__CONTROLLER__sSEED)")
    p.set_defaults(handler=run)


def _default_out(args: argparse.Namespace) -> Path:
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", args.controller)
    return Path("runs") / "shield" / f"{args.scenario}__{args.demand}__{name}__s{args.seed}"


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from rarl_safe.controllers import ControllerError, make_controller
    from rarl_safe.shield import ShieldConfig
    from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield, table, write_outputs

    try:
        cfg = ShieldRunConfig(scenario=args.scenario, controller=args.controller,
                              demand=args.demand, steps=args.steps, seed=args.seed,
                              av_share=args.av_share)
        # resolve the controller before SUMO starts: a bad name fails at once
        make_controller(args.controller, ShieldConfig())
    except (ControllerError, ValueError) as err:
        print(f"rarl-safe shield: error: {err}", file=sys.stderr)
        return 2
    out_dir = args.out if args.out is not None else _default_out(args)
    variants = [True] + ([False] if args.no_shield else [])
    results: dict[bool, dict[str, Any]] = {}
    print(f"shield: {cfg.scenario}, demand {cfg.demand}, controller {cfg.controller}, "
          f"{cfg.steps} steps, seed {cfg.seed}")
    for shielded in variants:
        run_cfg = ShieldRunConfig(**{**cfg.__dict__, "shielded": shielded})
        label = "shielded" if shielded else "unshielded"
        with tqdm(total=cfg.steps, desc=label, unit="step", file=sys.stderr,
                  disable=not sys.stderr.isatty()) as bar:
            try:
                results[shielded] = run_shield(run_cfg, progress=bar.update)
            except ControllerError as err:
                print(f"rarl-safe shield: error: {err}", file=sys.stderr)
                return 2
    shielded_res, unshielded_res = results[True], results.get(False)
    paths = write_outputs(out_dir, shielded_res, unshielded_res)
    print(table(shielded_res, unshielded_res))
    for v in shielded_res["at_fault_events"][:10]:
        print(f"  at fault (shielded): t={v['time_s']:.1f} s {v['at_fault']} [{v['rule']}] "
              f"{v['collider']} -> {v['victim']} ({v['kind']})")
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0

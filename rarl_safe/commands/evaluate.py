"""``rarl-safe evaluate``: a trained run's policy, and the idm controller on the same seeds."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rarl_safe.commands._arguments import UsageError, non_negative_int, positive_int
from rarl_safe.commands._out import add_force_argument, check_out, mark


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    p = subparsers.add_parser(
        "evaluate", help="evaluate a trained run's policy (and idm on the same seeds)",
        description="Runs the policy of RUN_DIR (a `rarl-safe train` run directory) on any "
                    "scenario, demand and seed list, deterministic, and the idm controller "
                    "on the same seeds; writes OUT/metrics.json with the per-episode means of "
                    "the evaluation keys of result.json and the same keys for idm under "
                    "\"idm\" (docs/learners/index.md).")
    p.add_argument("run_dir", metavar="RUN_DIR", type=Path,
                   help="a `rarl-safe train` run directory (its result.json and checkpoint)")
    p.add_argument("--scenario", default=None, help="default: the run's")
    p.add_argument("--demand", default=None, help="default: the run's")
    p.add_argument("--seeds", type=non_negative_int, nargs="+", default=None,
                   help="evaluation seeds (default: the run's eval_seed_base + k)")
    p.add_argument("--episodes", type=positive_int, default=5,
                   help="episodes when --seeds is not given")
    p.add_argument("--shield", choices=("on", "off"), default=None, help="default: the run's")
    p.add_argument("--out", type=Path, required=True, help="output directory (metrics.json)")
    add_force_argument(p)
    p.set_defaults(handler=_evaluate)


def _evaluate(args: argparse.Namespace) -> int:
    from rarl_safe._io import write_json_atomic
    from rarl_safe.learners.policy import evaluate_run

    if not args.run_dir.is_dir():
        raise UsageError(f"RUN_DIR {str(args.run_dir)!r}: not a folder")
    ours = check_out(args.out, "evaluate", force=args.force)  # bad input creates nothing
    try:
        metrics = evaluate_run(args.run_dir, scenario=args.scenario, demand=args.demand,
                               seeds=args.seeds, episodes=args.episodes,
                               shield=None if args.shield is None else args.shield == "on")
    except FileNotFoundError as err:
        raise UsageError(f"RUN_DIR {str(args.run_dir)!r}: {err}") from None
    out = args.out / "metrics.json"
    write_json_atomic(out, metrics, indent=1)
    if ours:
        mark(args.out, "evaluate")
    for name, m in (("policy", metrics), ("idm", metrics["idm"])):
        print(f"{name:>6}: at-fault collisions/episode {m['collisions_at_fault']:.2f}, "
              f"throughput {m['throughput_veh_per_h']:.0f} veh/h, mean speed "
              f"{m['mean_speed_mps']:.2f} m/s, cost {m['cost_mean']:.2f}")
    print(f"wrote {out}")
    return 0

"""``rarl-safe evaluate``: a trained run's policy, and the idm controller on the same seeds."""

from __future__ import annotations

import argparse
from typing import Any


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    p = subparsers.add_parser(
        "evaluate", help="evaluate a trained run's policy (and idm on the same seeds)",
        description="Runs the policy of RUN_DIR (a `rarl-safe train` run directory) on any "
                    "scenario, demand and seed list, deterministic, and the idm controller "
                    "on the same seeds; writes OUT/metrics.json with the per-episode means of "
                    "the evaluation keys of result.json and the same keys for idm under "
                    "\"idm\" (docs/learners/index.md).")
    p.add_argument("run_dir", metavar="RUN_DIR")
    p.add_argument("--scenario", default=None, help="default: the run's")
    p.add_argument("--demand", default=None, help="default: the run's")
    p.add_argument("--seeds", type=int, nargs="*", default=None,
                   help="evaluation seeds (default: the run's eval_seed_base + k)")
    p.add_argument("--episodes", type=int, default=5,
                   help="episodes when --seeds is not given")
    p.add_argument("--shield", choices=("on", "off"), default=None, help="default: the run's")
    p.add_argument("--out", required=True, help="output directory (metrics.json)")
    p.set_defaults(handler=_evaluate)


def _evaluate(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from rarl_safe.learners.policy import evaluate_run
    from rarl_safe.learners.run import write_atomic

    if args.episodes < 1:
        raise SystemExit(f"--episodes must be >= 1, got {args.episodes}")
    try:
        metrics = evaluate_run(Path(args.run_dir), scenario=args.scenario, demand=args.demand,
                               seeds=args.seeds, episodes=args.episodes,
                               shield=None if args.shield is None else args.shield == "on")
    except (FileNotFoundError, ValueError) as err:
        raise SystemExit(f"rarl-safe evaluate: {err}") from err
    out = Path(args.out) / "metrics.json"
    write_atomic(out, json.dumps(metrics, indent=1))
    for name, m in (("policy", metrics), ("idm", metrics["idm"])):
        print(f"{name:>6}: at-fault collisions/episode {m['collisions_at_fault']:.2f}, "
              f"throughput {m['throughput_veh_per_h']:.0f} veh/h, mean speed "
              f"{m['mean_speed_mps']:.2f} m/s, cost {m['cost_mean']:.2f}")
    print(f"wrote {out}")
    return 0

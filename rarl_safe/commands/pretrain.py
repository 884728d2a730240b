"""``rarl-safe pretrain``: an expert drives, DAgger relabels, the shared actor is cloned."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rarl_safe.commands._arguments import non_negative_int, positive_float, positive_int, share
from rarl_safe.commands._out import add_force_argument, check_out, mark


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    p = subparsers.add_parser(
        "pretrain", help="imitation warm-start: demonstrations of an expert (DAgger) and "
                         "behaviour cloning; `train --init DIR` starts from it",
        description="An expert drives the controlled vehicles; (observation, expert action) "
                    "pairs are collected, with DAgger relabelling of the states the cloned "
                    "policy visits; the shared actor is fitted by behaviour cloning and the "
                    "critics by regression. Writes DIR/demos.npz, DIR/policy.pt and "
                    "DIR/pretrain.json (docs/learners/imitation.md).")
    p.add_argument("--scenario", required=True, help="scenario id (or toy-constrained-v0)")
    p.add_argument("--demand", choices=("low", "medium", "heavy"), default="medium",
                   help="demand level")
    p.add_argument("--expert", choices=("idm", "sumo", "optimal"), default="idm",
                   help="idm or sumo (the built-in controllers); optimal on the toy task")
    p.add_argument("--steps", type=positive_int, default=6_000,
                   help="environment steps of demonstrations over all DAgger rounds")
    p.add_argument("--rounds", type=positive_int, default=3,
                   help="DAgger rounds (round 0: the expert)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of the demonstrations")
    p.add_argument("--episode-s", type=positive_float, default=60.0,
                   help="simulated seconds per episode")
    p.add_argument("--av-share", type=share, default=0.3,
                   help="share of the vehicles that the expert (then the policy) drives")
    p.add_argument("--out", type=Path, required=True, help="output directory")
    add_force_argument(p)
    p.set_defaults(handler=_pretrain)


def _pretrain(args: argparse.Namespace) -> int:
    from rarl_safe.learners.imitation import PretrainSpec, pretrain

    spec = PretrainSpec(scenario=args.scenario, demand=args.demand, expert=args.expert,
                        steps=args.steps, dagger_rounds=args.rounds, seed=args.seed,
                        episode_s=args.episode_s, av_share=args.av_share)
    ours = check_out(args.out, "pretrain", force=args.force)  # bad input creates nothing
    result = pretrain(spec, args.out)
    if ours:
        mark(args.out, "pretrain")
    for name in ("clone", "expert"):
        r = result[name]
        print(f"{name:>6}: return {r['return_mean']:.2f}, cost {r['cost_mean']:.2f}, "
              f"collisions {r['collisions_total']} (at fault {r['collisions_at_fault']}), "
              f"mean speed {r['mean_speed_mps']:.2f} m/s")
    print(f"wrote {args.out} in {result['wall_s']:.0f} s")
    return 0

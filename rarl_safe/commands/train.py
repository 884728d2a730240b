"""``rarl-safe train``: one training run (a :class:`rarl_safe.learners.run.RunSpec`)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from rarl_safe.commands._arguments import (
    UsageError,
    non_negative_int,
    positive_float,
    positive_int,
    share,
)
from rarl_safe.commands._out import add_force_argument, mark, owner, prepare_out


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    p = subparsers.add_parser(
        "train", help="train one method on one scenario (one RunSpec)",
        description="Train, evaluate and checkpoint one run; writes OUT/<run-id>/result.json "
                    "(docs/learners/index.md). An interrupted run resumes from its checkpoint.")
    p.add_argument("--method", required=True,
                   help="drarl, rarl-ac, mappo-l, macpo, biac or mappo")
    p.add_argument("--scenario", default="highway-merge-v0",
                   help="scenario id (or toy-constrained-v0)")
    p.add_argument("--demand", default="medium", help="low, medium or heavy")
    p.add_argument("--shield", choices=("on", "off"), default="on",
                   help="train with the shield between the policy and the vehicles")
    p.add_argument("--seed", type=non_negative_int, default=0, help="training seed")
    p.add_argument("--steps", type=positive_int, default=None,
                   help="training environment steps (default: the method family's budget, "
                        "DEFAULT_STEPS: reaches the plateau within 30 minutes on 2 cores; "
                        "docs/learners/index.md)")
    p.add_argument("--init", default="none", metavar="DIR|none",
                   help="start from the demonstrations of a `rarl-safe pretrain` directory "
                        "(behaviour cloning of the actor, critics by regression) or from a "
                        "random initialisation (none, the default)")
    p.add_argument("--eval-every", type=positive_int, default=5_000,
                   help="env steps between evaluations")
    p.add_argument("--eval-episodes", type=positive_int, default=3,
                   help="episodes per evaluation (fixed evaluation seeds)")
    p.add_argument("--episode-s", type=positive_float, default=60.0,
                   help="simulated seconds per episode")
    p.add_argument("--av-share", type=share, default=0.3,
                   help="share of the vehicles that the policy drives")
    p.add_argument("--workers", type=positive_int, default=1, help="parallel SUMO processes")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="method config override (VALUE parsed as JSON, else a string); "
                        "nested keys with dots, e.g. lagrange.mode=pid")
    p.add_argument("--out", default="runs", help="directory of the run directories")
    p.add_argument("--no-resume", action="store_true", help="start over even if a checkpoint "
                                                             "or result exists")
    add_force_argument(p)
    p.set_defaults(handler=_train)


#: Default budgets (env steps) per method: on-policy methods at ~60-70 env steps/s on a
#: loaded 2-core machine (highway, medium demand, with the posterior in the loop and the
#: final 5-episode evaluation) fit 30 minutes with about 100_000 steps; DRARL's per-step
#: updates are slower (docs/learners/index.md).
DEFAULT_STEPS = {"drarl": 60_000, "rarl-ac": 100_000, "mappo-l": 100_000, "macpo": 100_000,
                 "biac": 80_000, "mappo": 100_000}


def parse_overrides(items: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise UsageError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            value: Any = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        node = out
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def _train(args: argparse.Namespace) -> int:
    from pathlib import Path

    from rarl_safe.learners.checkpoint import CheckpointError
    from rarl_safe.learners.common.finite import NonFiniteError
    from rarl_safe.learners.run import CHECKPOINT, FAILED, RunSpec, method_config, train_run

    if args.method not in DEFAULT_STEPS:
        raise UsageError(f"--method: unknown method {args.method!r}; valid methods are "
                         f"{list(DEFAULT_STEPS)}")
    steps = args.steps if args.steps is not None else DEFAULT_STEPS[args.method]
    init = None if args.init in ("none", "") else str(Path(args.init))
    if init is not None and not (Path(init) / "demos.npz").exists():
        raise UsageError(f"--init {args.init}: no demos.npz there (run `rarl-safe pretrain "
                         f"--out {args.init}` first, or pass --init none)")
    spec = RunSpec(method=args.method, scenario=args.scenario, demand=args.demand,
                   shield=args.shield == "on", seed=args.seed, total_env_steps=steps, init=init,
                   eval_every_steps=args.eval_every, eval_episodes=args.eval_episodes,
                   episode_s=args.episode_s, av_share=args.av_share, n_workers=args.workers,
                   config_overrides=parse_overrides(args.set))
    from rarl_safe._progress import StepProgress

    method_config(spec)  # a bad --set fails here, before the run folder exists
    run_dir = Path(args.out) / spec.run_id()
    legacy = (run_dir / CHECKPOINT).exists() or (run_dir / "result.json").exists()
    if legacy and owner(run_dir) is None:
        mark(run_dir, "train")  # a run written before the output marker: ours, resumable
    prepare_out(run_dir, "train", force=args.force)
    print(f"run {spec.run_id()} -> {run_dir}")
    with StepProgress(spec.total_env_steps, "train", "env step") as bar:

        def progress(p: dict[str, Any]) -> None:  # at every checkpoint (30 s) or evaluation
            bar.update(int(p["env_steps"]) - bar.n)

        try:
            result = train_run(spec, run_dir, resume=not args.no_resume, progress=progress)
        except CheckpointError as err:
            raise UsageError(f"{err}; --no-resume starts the run over") from None
        except NonFiniteError as err:  # the run failed (not bad input): exit 1, one line
            print(f"rarl-safe train: run FAILED: {err} (recorded in {run_dir / FAILED}; the "
                  "last checkpoint is from before it)", file=sys.stderr)
            return 1
    last = result["evaluations"][-1]
    print(f"done in {result['wall_s']:.0f} s: return {last['return_mean']:.2f}, cost "
          f"{last['cost_mean']:.2f}, collisions {last['collisions_total']} "
          f"(at fault {last['collisions_at_fault']}), context accuracy "
          f"{last['context_accuracy']}")
    return 0

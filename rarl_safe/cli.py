"""The ``rarl-safe`` command line: one entry point, one subcommand per job."""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Sequence

from rarl_safe.commands._arguments import (
    OneLineParser,
    UsageError,
    non_negative_int,
    positive_float,
    positive_int,
    run_handler,
)
from rarl_safe.commands._out import add_force_argument


class HelpFormatter(argparse.HelpFormatter):
    """One ``--help`` style for every subcommand: each option's default as "(default: X)",
    added where the help text does not already say it; none for required options, flags,
    positionals or options without a default (no "(default: None)")."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = re.sub(r"\(default (?!:)", "(default: ", action.help or "")
        default = action.default
        if ("default" in text or action.required or not action.option_strings
                or default is None or default is False or default == []
                or default is argparse.SUPPRESS):
            return text
        return f"{text} (default: %(default)s)".strip()


def _shield_demo(args: argparse.Namespace) -> int:
    from rarl_safe.shield import Scene, Shield, ShieldConfig, ShieldResult
    from rarl_safe.shielded_sumo.platoon import PlatoonConfig, run_platoon

    shield = Shield(ShieldConfig(dt_s=args.dt), backend=args.backend)
    config = PlatoonConfig(followers=args.vehicles)
    printed = 0

    def report(step: int, scene: Scene, out: ShieldResult) -> None:
        nonlocal printed
        lines = out.explain()
        if not lines or printed >= args.max_lines:
            return
        print(
            f"t={step * args.dt:6.1f} s  leader {scene.speed_mps[0]:5.2f} m/s  "
            f"[{out.status}, {out.solve_time_s * 1e6:.0f} us]"
        )
        for line in lines:
            print("   " + line)
        printed += 1 + len(lines)

    print(
        f"shield-demo: 1 human leader + {args.vehicles} shielded followers with a careless "
        f"controller, {args.steps} steps of {args.dt} s, backend {args.backend}, seed {args.seed}"
    )
    print("(risk here is a simple inverse-TTC proxy; the leader brakes at the assumed worst case)")
    stats = run_platoon(shield, config, args.steps, args.seed, on_step=report)
    if printed >= args.max_lines:
        print(f"... (further steps not printed; --max-lines {args.max_lines})")
    print(
        f"summary: min gap {stats['min_gap_m']:.2f} m, interventions {int(stats['interventions'])}"
        f", fallback vehicle-steps {int(stats['fallbacks'])}, QP workspace builds "
        f"{shield.qp_setups}"
    )
    collided = stats["min_gap_m"] <= 0.0
    print("collision!" if collided else "no collision: every gap stayed positive")
    return 1 if collided else 0


def _scenarios(args: argparse.Namespace) -> int:
    from scenarios import DEMAND_LEVELS, demand_table, get_spec, list_scenarios

    table: dict[str, dict[str, dict[str, float]]] = {}
    for scenario_id, level, entry, vph in demand_table():
        table.setdefault(scenario_id, {}).setdefault(entry, {})[level] = vph
    for scenario_id in list_scenarios():
        spec = get_spec(scenario_id)
        print(f"{scenario_id}: {spec.description}")
        print(f"  {'entry':<12}" + "".join(f"{lvl + ' [veh/h]':>16}" for lvl in DEMAND_LEVELS))
        for entry, by_level in table.get(scenario_id, {}).items():
            cells = "".join(f"{by_level.get(lvl, 0.0):>16.0f}" for lvl in DEMAND_LEVELS)
            print(f"  {entry:<12}{cells}")
    return 0


def _risk_eval(args: argparse.Namespace) -> int:
    from rarl_safe.commands._out import prepare_out
    from rarl_safe.risk.offline import evaluate

    # the options are the risk module's (shared with its own main); checked here, before SUMO
    if not (math.isfinite(args.duration_s) and args.duration_s > 0.0):
        raise UsageError(f"--duration-s must be a number > 0, got {args.duration_s}")
    for option, seeds in (("--train-seeds", args.train_seeds), ("--test-seeds", args.test_seeds)):
        if min(seeds) < 0:
            raise UsageError(f"{option} must be integers >= 0, got {seeds}")
    if args.replay_data is not None and not args.replay_data.is_dir():
        raise UsageError(f"--replay-data {args.replay_data}: no such folder")
    if args.cache is not None and args.cache.exists() and not args.cache.is_dir():
        raise UsageError(f"--cache {args.cache}: is a file, not a folder")
    prepare_out(args.out, "risk-eval", force=args.force)
    return evaluate.run(args)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``rarl-safe`` (exposed for docs and tests)."""
    parser = OneLineParser(
        prog="rarl-safe",
        description="Risk-adaptive safety shield for multi-agent RL on autonomous vehicles.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo = sub.add_parser(
        "shield-demo",
        help="shield a platoon step by step and print what was changed and why",
        description="A human leader that brakes at random times and shielded followers driven "
        "by a careless controller; prints every intervention with its reason.",
    )
    demo.add_argument("--vehicles", type=positive_int, default=5,
                      help="shielded followers (default 5)")
    demo.add_argument("--steps", type=positive_int, default=300, help="steps to run (default 300)")
    demo.add_argument("--dt", type=positive_float, default=0.1,
                      help="step length [s] (default 0.1)")
    demo.add_argument("--seed", type=non_negative_int, default=0, help="random seed (default 0)")
    demo.add_argument("--backend", default="osqp", help="QP backend (default osqp)")
    demo.add_argument("--max-lines", type=non_negative_int, default=60,
                      help="lines of detail to print")
    demo.set_defaults(handler=_shield_demo)
    scen = sub.add_parser(
        "scenarios",
        help="list the scenario ids with their demand table",
        description="The registered SUMO scenarios and the vehicles per hour of each entry at "
        "every demand level.",
    )
    scen.set_defaults(handler=_scenarios)
    risk_eval = sub.add_parser(
        "risk-eval",
        help="fit and evaluate the risk models on SUMO rollouts (and recorded scenes)",
        description="Collect labelled SUMO rollouts of every scenario family and demand, fit "
        "the risk models, and write metrics.json (AUROC, Brier, ECE per model and the TTC "
        "baseline, context accuracy) and the reliability diagram to --out.",
    )
    from rarl_safe.risk.offline.evaluate import add_arguments

    add_arguments(risk_eval)
    add_force_argument(risk_eval)
    risk_eval.set_defaults(handler=_risk_eval)
    from rarl_safe.commands import register_all

    register_all(sub)
    for subparser in sub.choices.values():
        subparser.formatter_class = HelpFormatter
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rarl-safe`` console script."""
    parser = build_parser()
    try:
        args, unknown = parser.parse_known_args(argv)
        if unknown:  # reported by the subcommand's parser, so that the message names it
            sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
            sub.choices[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    except SystemExit as exit_info:  # --help exits 0 as usual; bad arguments return 2
        if exit_info.code in (0, None):
            raise
        return int(exit_info.code) if isinstance(exit_info.code, int) else 2
    args.argv = list(sys.argv[1:] if argv is None else argv)  # what was asked: records name it
    return run_handler(args.command, args.handler, args)  # bad input: one line, exit 2


if __name__ == "__main__":
    sys.exit(main())

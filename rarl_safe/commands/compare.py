"""``rarl-safe compare``: train and evaluate every method with and without the shield."""

from __future__ import annotations

import argparse
from typing import Any

from rarl_safe.commands._arguments import non_negative_int, positive_int
from rarl_safe.commands._out import add_force_argument, mark, owner, prepare_out

_PROFILE_NAMES = ("smoke", "quick", "paper")


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Add the ``compare`` parser."""
    parser = subparsers.add_parser(
        "compare",
        help="train and evaluate every method x shield on/off x scenario x demand x seed",
        description="The constrained-versus-shaping comparison: every run of the profile's grid "
        "is an independent task (local worker processes or Ray), finished runs are skipped on "
        "restart, failed runs are retried once and then reported; at the end the tables and "
        "plots are rebuilt from the stored results (as `rarl-safe report DIR` does). "
        "Profiles: smoke (CI, minutes), quick (under 30 min on 2 cores), paper (full grid).",
    )
    parser.add_argument("--profile", choices=_PROFILE_NAMES, default="quick",
                        help="grid and per-run budget (default quick)")
    parser.add_argument("--methods", nargs="+", metavar="METHOD",
                        help="method ids (default: the profile's; drarl rarl-ac mappo-l macpo "
                        "biac mappo)")
    parser.add_argument("--scenarios", nargs="+", metavar="SCENARIO",
                        help="scenario ids (default: the profile's)")
    parser.add_argument("--demand", nargs="+", metavar="LEVEL",
                        help="demand levels low/medium/heavy (default: the profile's)")
    parser.add_argument("--seeds", type=positive_int, metavar="N",
                        help="training seeds 0..N-1 (default: the profile's)")
    parser.add_argument("--shield", choices=("on", "off", "both"), default="both",
                        help="shield setting of the runs (default both)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local",
                        help="local worker processes or a Ray cluster (default local)")
    parser.add_argument("--address", default=None,
                        help="Ray cluster address (ray.init(address=...)); default: local Ray")
    parser.add_argument("--workers", type=positive_int, default=None, metavar="N",
                        help="CPU cores to fill with runs (local backend, and the local Ray); "
                        "default: all cores of this machine")
    parser.add_argument("--retries", type=non_negative_int, default=1,
                        help="extra attempts for a failed run before it is reported (default 1)")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="output directory (default compare-<profile>)")
    parser.add_argument("--report-seed", type=non_negative_int, default=0,
                        help="seed of the bootstrap generator of the tables (default 0)")
    add_force_argument(parser)
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    import shlex
    import sys
    import time
    from pathlib import Path

    from rarl_safe.experiments.profiles import PROFILES
    from rarl_safe.experiments.report import build_report
    from rarl_safe.experiments.sweep import SweepInterrupted, SweepOptions, run_sweep

    shields = {"on": (True,), "off": (False,), "both": (True, False)}[args.shield]
    if args.seeds is not None and args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    profile = PROFILES[args.profile].narrowed(
        methods=args.methods, scenarios=args.scenarios, demands=args.demand, seeds=args.seeds,
        shields=shields,
    )
    options = SweepOptions(
        backend=args.backend, address=args.address, max_cpus=args.workers, retries=args.retries
    )
    out = Path(args.out or f"compare-{profile.name}")
    if (out / "sweep.json").is_file() and owner(out) is None:
        mark(out, "compare")  # a sweep written before the output marker: ours, resumable
    prepare_out(out, "compare", force=args.force)
    fields = profile.spec_fields()
    print(
        f"compare: profile {profile.name}, {len(fields)} runs ({len(profile.methods)} methods x "
        f"{len(profile.scenarios)} scenarios x {len(profile.demands)} demands x "
        f"{len(profile.shields)} shield settings x {profile.seeds} seeds), backend "
        f"{options.backend}, output {out}",
        flush=True,
    )
    start = time.monotonic()
    try:
        summary = run_sweep(
            fields, out, options,
            # the program's name, not argv[0] (a path of this machine), and the arguments
            # main() parsed (sys.argv is the caller's when main is called with a list)
            meta={"profile": profile.name, "command": shlex.join(["rarl-safe", *args.argv])},
        )
    except SweepInterrupted as err:
        print(f"compare: interrupted ({err}); run the same command again to resume",
              file=sys.stderr)
        return 130
    report = build_report(out, seed=args.report_seed)
    print(
        f"compare: {summary.count('done')} runs trained, {summary.count('skipped')} already "
        f"finished, {len(summary.failed)} failed, wall {time.monotonic() - start:.0f} s; "
        f"tables in {out / 'tables'}, plots in {out / 'plots'}"
    )
    for failure in summary.failed:
        print(f"  FAILED {failure.run_id} after {failure.attempts} attempt(s); see "
              f"{out / 'failures.json'} and {out / 'runs' / failure.run_id / 'worker.log'}")
    if report.missing:
        print(f"  {len(report.missing)} run(s) of the grid have no result", file=sys.stderr)
    return 1 if summary.failed else 0

"""``rarl-safe compare``: train and evaluate every method with and without the shield."""

from __future__ import annotations

import argparse
from typing import Any

from rarl_safe.commands._arguments import non_negative_int, positive_int
from rarl_safe.commands._out import add_force_argument, mark, owner, prepare_out

_PROFILE_NAMES = ("smoke", "quick", "standard", "paper")
_COSTS = "benchmarks/results/compare_cost.json"


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Add the ``compare`` parser."""
    parser = subparsers.add_parser(
        "compare",
        help="train and evaluate every method x shield on/off x scenario x demand x seed",
        description="The constrained-versus-shaping comparison: every run of the profile's grid "
        "is an independent task (local worker processes or Ray), finished runs are skipped on "
        "restart, failed runs are retried once and then reported; at the end the tables and "
        "plots are rebuilt from the stored results (as `rarl-safe report DIR` does). "
        "Profiles: smoke (CI, minutes), quick (the demo: minutes on 2 cores), standard (the "
        "comparison that answers the question; `--estimate` says how long), paper (full grid). "
        "Profiles with a warm start first run `rarl-safe pretrain` once per family (DIR/pretrain), "
        "and those with a sanity reference evaluate it on the same seeds (DIR/reference).",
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
    parser.add_argument("--from-scratch", action="store_true",
                        help="also run the profile's from-scratch arm (its scratch methods "
                        "from random weights, same grid and budget) into DIR/scratch")
    parser.add_argument("--estimate", action="store_true",
                        help="print the grid's runs and its wall time on --cores cores from the "
                        "measured per-step costs (--costs) and exit without training")
    parser.add_argument("--costs", default=_COSTS, metavar="FILE",
                        help=f"per-step costs of benchmarks/compare_cost.py (default {_COSTS})")
    parser.add_argument("--cores", type=positive_int, default=2, metavar="N",
                        help="cores the --estimate assumes (default 2)")
    add_force_argument(parser)
    parser.set_defaults(handler=_run)


STAGES_MODULE = "rarl_safe.experiments.stages"


def _estimate(profile: Any, costs_path: Any, cores: int, from_scratch: bool) -> int:
    from rarl_safe.experiments._io import read_json
    from rarl_safe.experiments.budget import estimate

    if not costs_path.is_file():
        raise ValueError(f"--costs {costs_path}: no such file (run benchmarks/compare_cost.py)")
    got = estimate(profile, read_json(costs_path), cores=cores, from_scratch=from_scratch)
    print(f"compare --estimate: profile {profile.name}, {got.runs} training runs and "
          f"{got.tasks} warm-start/reference tasks, {got.cpu_s / 3600:.1f} CPU-hours, about "
          f"{got.wall_s / 3600:.1f} h on {got.cores} idle cores (per-step costs from "
          f"{costs_path})")
    if got.unmeasured_methods:
        print(f"  costed as the mean of the measured methods: {', '.join(got.unmeasured_methods)}")
    return 0


def _run(args: argparse.Namespace) -> int:
    import dataclasses
    import shlex
    import sys
    import time
    from pathlib import Path

    from rarl_safe.experiments.profiles import PROFILES
    from rarl_safe.experiments.report import build_report
    from rarl_safe.experiments.stages import PRETRAIN_DIR, REFERENCE_DIR, SCRATCH_DIR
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
    if args.estimate:
        return _estimate(profile, Path(args.costs), args.cores, args.from_scratch)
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
    # the program's name, not argv[0] (a path of this machine), and the arguments main()
    # parsed (sys.argv is the caller's when main is called with a list)
    meta = {"profile": profile.name, "command": shlex.join(["rarl-safe", *args.argv])}
    stage_options = dataclasses.replace(options, learner_module=STAGES_MODULE)
    scratch = profile.scratch_arm() if args.from_scratch else None
    try:
        if profile.pretrain_tasks():
            print(f"compare: warm start, {len(profile.pretrain_tasks())} pretrain task(s) "
                  f"into {out / PRETRAIN_DIR}", flush=True)
            warm = run_sweep([dataclasses.asdict(t) for t in profile.pretrain_tasks()],
                             out / PRETRAIN_DIR, stage_options, meta=meta)
            if warm.failed:
                for failure in warm.failed:
                    print(f"  FAILED warm start {failure.run_id}; see "
                          f"{out / PRETRAIN_DIR / 'runs' / failure.run_id / 'worker.log'}",
                          file=sys.stderr)
                return 1
        summary = run_sweep(fields, out, options, meta=meta)
        if profile.reference_tasks():
            print(f"compare: sanity reference `{profile.reference_controller}`, "
                  f"{len(profile.reference_tasks())} evaluation(s) into {out / REFERENCE_DIR}",
                  flush=True)
            ref = run_sweep([dataclasses.asdict(t) for t in profile.reference_tasks()],
                            out / REFERENCE_DIR, stage_options, meta=meta)
            summary.outcomes.update({f"reference/{k}": v for k, v in ref.outcomes.items()})
        if scratch is not None:
            print(f"compare: from-scratch arm, {len(scratch.spec_fields())} runs into "
                  f"{out / SCRATCH_DIR}", flush=True)
            cold = run_sweep(scratch.spec_fields(), out / SCRATCH_DIR, options, meta=meta)
            summary.outcomes.update({f"scratch/{k}": v for k, v in cold.outcomes.items()})
            build_report(out / SCRATCH_DIR, seed=args.report_seed)
    except SweepInterrupted as err:
        print(f"compare: interrupted ({err}); run the same command again to resume",
              file=sys.stderr)
        return 130
    report = build_report(out, seed=args.report_seed)
    # the reference controller is evaluated, not trained: counted apart from the learners
    reference = [k for k in summary.outcomes if k.startswith("reference/")]
    done_reference = sum(1 for k in reference if summary.outcomes[k].status == "done")
    evaluated = f" (+ {done_reference} reference runs evaluated)" if reference else ""
    print(
        f"compare: {summary.count('done') - done_reference} runs trained{evaluated}, "
        f"{summary.count('skipped')} already "
        f"finished, {len(summary.failed)} failed, wall {time.monotonic() - start:.0f} s; "
        f"tables in {out / 'tables'}, plots in {out / 'plots'}, findings in {out / 'README.md'}"
    )
    for failure in summary.failed:
        print(f"  FAILED {failure.run_id} after {failure.attempts} attempt(s); see "
              f"{out / 'failures.json'} and {out / 'runs' / failure.run_id / 'worker.log'}")
    if report.missing:
        print(f"  {len(report.missing)} run(s) of the grid have no result", file=sys.stderr)
    return 1 if summary.failed else 0

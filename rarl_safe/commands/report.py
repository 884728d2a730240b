"""``rarl-safe report DIR``: rebuild tables and plots of a sweep from its stored results."""

from __future__ import annotations

import argparse
from typing import Any

from rarl_safe.commands._arguments import non_negative_int, positive_int


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Add the ``report`` parser."""
    parser = subparsers.add_parser(
        "report",
        help="rebuild the tables and plots of a `compare` output directory without rerunning",
        description="Read DIR/runs/*/result.json (finished runs only) and write DIR/results.csv, "
        "per-run metrics.json/metrics.csv, DIR/tables/ (Tables 3, 4, 5 as Markdown and CSV, "
        "95 % bootstrap intervals over seeds), DIR/plots/ and DIR/report.html (one "
        "self-contained page: tables, plots, links to clips).",
    )
    parser.add_argument("dir", metavar="DIR", help="output directory of `rarl-safe compare`")
    parser.add_argument("--seed", type=non_negative_int, default=0,
                        help="seed of the bootstrap generator (default 0)")
    parser.add_argument("--n-boot", type=positive_int, default=2000,
                        help="bootstrap resamples (default 2000)")
    parser.add_argument("--reference", default="mappo",
                        help="reference method of the relative figures (default mappo)")
    parser.add_argument("--reference-shield", choices=("on", "off"), default="off",
                        help="shield setting of the reference (default off)")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from rarl_safe.experiments.report import build_report

    if args.n_boot < 100:
        raise ValueError(f"--n-boot must be >= 100 for a 95 % interval, got {args.n_boot}")
    out = Path(args.dir)
    if not out.is_dir():
        raise ValueError(f"DIR {out}: no such folder")
    if not (out / "runs").is_dir():
        raise ValueError(f"DIR {out}: not the output of `rarl-safe compare` (no runs/ folder)")
    summary = build_report(
        out, seed=args.seed, n_boot=args.n_boot,
        reference=(args.reference, args.reference_shield == "on"),
    )
    print(f"report: {summary.runs} finished runs -> {out / 'results.csv'}")
    for path in [*summary.tables, *summary.plots, *([summary.html] if summary.html else []),
                 *([summary.readme] if summary.readme else [])]:
        print(f"  {path}")
    if summary.failed:
        print(f"  {len(summary.failed)} failed run(s) not in the figures: see failures.json")
    if summary.missing:
        print(f"  {len(summary.missing)} run(s) of the last grid have no result yet")
    return 0

"""``rarl-safe verify``: prove the shield's lemmas for a configuration (docs/verify.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rarl_safe.commands._arguments import existing_file, positive_float
from rarl_safe.commands._out import add_force_argument, prepare_out


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Add the ``verify`` subcommand."""
    parser = subparsers.add_parser(
        "verify",
        help="prove the shield's safety lemmas with z3 for a configuration",
        description="Decide every lemma of docs/verify.md (fallback feasibility, forward "
        "invariance, conservativeness of the linear rows, no collision; lane changes and "
        "conflict zones) with z3 over the whole state box of the configuration, and write "
        "DIR/verify.md and DIR/verify.json. Exit status 0 only if every lemma is PROVED, 1 if "
        "any is REFUTED or UNKNOWN, 2 on bad input.",
    )
    parser.add_argument(
        "--config",
        type=existing_file,
        default=None,
        help="TOML file whose keys are ShieldConfig's field names ([risk] table for the "
        "RiskSchedule); unknown keys are rejected (default: ShieldConfig())",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("runs") / "verify",
        help="report folder (default %(default)s)",
    )
    parser.add_argument(
        "--timeout", type=positive_float, default=None,
        help="z3 seconds per lemma (default 30)"
    )
    parser.add_argument(
        "--lemma",
        action="append",
        default=None,
        metavar="NAME",
        help="decide only this lemma (and the lemmas it relies on); repeatable",
    )
    parser.add_argument(
        "--unchecked",
        action="store_true",
        help="build the configuration WITHOUT the ShieldConfig validators, to see which lemma "
        "a deliberately unsafe configuration breaks (verification only)",
    )
    add_force_argument(parser)
    parser.set_defaults(handler=_run)


def load_config(path: Path | None, *, unchecked: bool = False) -> Any:
    """The ShieldConfig of a TOML file (None: the default configuration)."""
    from rarl_safe.shield import ShieldConfig

    if path is None:
        return ShieldConfig()
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    try:
        values = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ValueError(f"cannot read --config {path}: {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"--config {path} is not valid TOML: {err}") from err
    if unchecked:
        from rarl_safe.verify.unchecked import unchecked_config

        return unchecked_config(**values)
    return ShieldConfig.from_dict(values)


def _run(args: argparse.Namespace) -> int:
    from rarl_safe.verify.report import write_report
    from rarl_safe.verify.run import DEFAULT_TIMEOUT_S, verify_config

    timeout = DEFAULT_TIMEOUT_S if args.timeout is None else float(args.timeout)
    if not timeout > 0.0:
        raise ValueError(f"--timeout must be positive, got {args.timeout}")
    cfg = load_config(args.config, unchecked=args.unchecked)
    prepare_out(args.out, "verify", force=args.force)
    only = tuple(args.lemma) if args.lemma else None
    from rarl_safe._progress import StepProgress

    bars: list[StepProgress] = []

    def progress(done: int, total: int) -> None:
        if not bars:
            bars.append(StepProgress(total, "verify", "lemma"))
        bars[0].update(done - bars[0].n)

    try:
        report = verify_config(cfg, timeout, only=only, progress=progress)
    finally:
        for bar in bars:
            bar.close()
    json_path, md_path = write_report(report, args.out)
    for r in [*report.lemmas, *report.findings]:
        tag = " (finding, outside the verdict)" if r.advisory else ""
        extra = ""
        if r.result == "REFUTED" and r.counterexample:
            extra = "  counterexample: " + ", ".join(
                f"{k}={v:.6g}" for k, v in r.counterexample.items()
            )
        elif r.result == "UNKNOWN":
            extra = f"  ({r.reason})"
        print(f"{r.result:8s} {r.seconds:7.2f} s  {r.name}{tag}{extra}")
    for text in report.refused:
        print(f"REFUSED  {text}")
    verdict = report.verdict()
    findings = [r for r in report.findings if r.result != "PROVED"]
    if findings:
        verdict += (
            " (findings outside the verdict: "
            + ", ".join(f"{r.name} {r.result}" for r in findings)
            + ")"
        )
    print(f"{verdict}; {report.seconds:.1f} s; report: {md_path}, {json_path}")
    return 0 if report.proved else 1

"""verify.json and verify.md, written atomically."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from rarl_safe._io import write_text_atomic
from rarl_safe.verify.run import VerifyReport


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (:func:`rarl_safe._io.write_text_atomic`)."""
    write_text_atomic(path, text)


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)  # JSON has no nan/inf
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def to_json(report: VerifyReport) -> str:
    """The report as JSON text."""
    return json.dumps(_jsonable(report.to_dict()), indent=2, sort_keys=False) + "\n"


def _fmt(cex: dict[str, float] | None) -> str:
    if not cex:
        return ""
    return ", ".join(f"{k} = {v:.6g}" for k, v in cex.items())


def to_markdown(report: VerifyReport) -> str:
    """The report as a Markdown page."""
    lines = [
        "# rarl-safe verify",
        "",
        f"Verdict: **{report.verdict()}**. {len(report.lemmas)} lemmas in {report.seconds:.1f} s "
        f"(z3 {report.z3_version}, at most {report.timeout_s:g} s per lemma).",
        "",
    ]
    if report.refused:
        lines += ["## Refused: fields outside their declared ranges", ""]
        lines += [f"- {text}" for text in report.refused] + [""]
    lines += [
        "| lemma | result | seconds | statement |",
        "| --- | --- | --- | --- |",
    ]
    for r in report.lemmas:
        lines.append(f"| `{r.name}` | {r.result} | {r.seconds:.2f} | {r.statement} |")
    if report.findings:
        lines += ["", "## Findings (advisory checks of secondary claims, outside the verdict)", ""]
        lines += ["| check | result | seconds | statement |", "| --- | --- | --- | --- |"]
        for r in report.findings:
            lines.append(f"| `{r.name}` | {r.result} | {r.seconds:.2f} | {r.statement} |")
    lines += ["", "## Counterexamples and open lemmas", ""]
    open_ones = [r for r in [*report.lemmas, *report.findings] if r.result != "PROVED"]
    if not open_ones:
        lines.append("None.")
    for r in open_ones:
        lines.append(f"- `{r.name}` {r.result}: {_fmt(r.counterexample) or r.reason}")
    lines += ["", "## How each lemma was decided", ""]
    for r in [*report.lemmas, *report.findings]:
        lines.append(f"- `{r.name}`: {r.method}" + (f" ({r.reason})" if r.reason else ""))
        for ob in r.obligations:
            lines.append(f"  - {ob['name']}: {ob['result']} in {ob['seconds']:.2f} s")
    lines += ["", "## Assumptions", ""] + [f"- {a}" for a in report.assumptions]
    lines += ["", "## Parameter box", ""]
    lines += [f"- `{k}`: {v}" for k, v in report.box.items()]
    lines += ["", "## Configuration", "", "```json", json.dumps(report.config, indent=2), "```", ""]
    return "\n".join(lines)


def write_report(report: VerifyReport, out_dir: Path) -> tuple[Path, Path]:
    """Write ``out_dir/verify.json`` and ``out_dir/verify.md``; returns their paths."""
    json_path, md_path = out_dir / "verify.json", out_dir / "verify.md"
    write_atomic(json_path, to_json(report))
    write_atomic(md_path, to_markdown(report))
    return json_path, md_path

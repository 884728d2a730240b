"""The shared pieces of docs/tables.py and its renderers: reading a result file, formatting a
figure, a key path into JSON, a Markdown table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def load(root: Path, rel: str) -> Any:
    with (root / rel).open(encoding="utf-8") as fh:
        return json.load(fh)


def fmt(value: Any, spec: str) -> str:
    """``value`` by a Python format spec; ``n``: an integer with spaces between thousands; a
    spec ending in ``*FACTOR`` or ``/DIVISOR`` formats ``value`` scaled (``.3f*1e3``: seconds
    as ms, ``.0f/60``: seconds as minutes)."""
    if value is None:
        return "-"
    spec, _, factor = spec.partition("*")
    spec, _, divisor = spec.partition("/")
    if factor:
        value = value * float(factor)
    if divisor:
        value = value / float(divisor)
    if spec == "n":
        return f"{int(value):,}".replace(",", " ")
    return format(value, spec)


def lookup(data: Any, key: str) -> Any:
    """``data``'s item at the dotted ``key`` (``%20`` in a key part stands for a space)."""
    for part in (p.replace("%20", " ") for p in key.split(".")):
        data = data[int(part)] if isinstance(data, list) else data[part]
    return data


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"

"""Atomic file writes: every aggregate file appears complete or not at all.

A sweep can be killed at any moment; readers (``rarl-safe report``, a resumed sweep) must never
see half a CSV or a truncated JSON, so each file is written to a temporary name in the same
directory and moved into place with ``os.replace`` (atomic on POSIX within one filesystem). The
writers live in :mod:`rarl_safe._io` (strict JSON: never a bare NaN); this module adds the CSV
writer of the tables.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from rarl_safe._io import (
    UnreadableFile,
    dumps_strict,
    json_safe,
    read_json,
    write_atomic,
    write_json_atomic,
    write_text_atomic,
)

__all__ = ["UnreadableFile", "dumps_strict", "format_cell", "json_safe", "read_json",
           "write_atomic", "write_csv_atomic", "write_json_atomic", "write_text_atomic"]


def format_cell(value: Any) -> str:
    """CSV cell text: floats with full precision, NaN/None as the empty string."""
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def write_csv_atomic(
    path: Path, header: Sequence[str], rows: Iterable[Sequence[Any] | Mapping[str, Any]]
) -> None:
    """Write a CSV with ``header`` and ``rows`` (sequences or mappings keyed by header)."""
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(header)
    for row in rows:
        cells = [row.get(h) for h in header] if isinstance(row, Mapping) else list(row)
        out.writerow([format_cell(c) for c in cells])
    write_text_atomic(path, buf.getvalue())

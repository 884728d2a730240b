"""An ``--out`` folder never overwrites someone else's files.

:func:`prepare_out` accepts a folder that does not exist yet (it creates it), an empty folder,
or one that this command wrote before (its resumable output, marked by :data:`MARKER`, a small
JSON file naming the command). Anything else is a :class:`~rarl_safe.commands._arguments.
UsageError` that says what is there, unless ``force`` (``--force``, added by
:func:`add_force_argument`). An ``--out`` that is a file, or a folder that cannot be created or
written, is a one-line error too.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

from rarl_safe.commands._arguments import UsageError

MARKER = ".rarl-safe-output.json"
_SHOWN = 5


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--force`` flag of a command with an ``--out`` folder."""
    parser.add_argument("--force", action="store_true",
                        help="write into a non-empty --out folder that is not this command's "
                             "own output (files of the same names are replaced)")


def owner(path: Path) -> str | None:
    """The command that marked ``path`` as its output, or None."""
    try:
        data = json.loads((path / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data.get("command") if isinstance(data, dict) else None


def _listing(path: Path) -> str:
    names = sorted(p.name + ("/" if p.is_dir() else "") for p in path.iterdir()
                   if p.name != MARKER)
    shown = ", ".join(names[:_SHOWN])
    more = f", ... ({len(names)} entries)" if len(names) > _SHOWN else ""
    return shown + more


def mark(path: Path, command: str) -> None:
    """Record that ``path`` is ``command``'s output (for a folder it wrote before the marker)."""
    (path / MARKER).write_text(json.dumps({"command": command}) + "\n", encoding="utf-8")


def prepare_out(path: Path, command: str, *, force: bool = False, option: str = "--out") -> Path:
    """Check and create ``path`` as ``command``'s output folder, and mark it as such."""
    path = Path(path)
    for above in (path, *path.parents):
        if above.exists():
            if not above.is_dir():
                what = "is a file" if above == path else f"is inside {above}, a file"
                raise UsageError(f"{option} {path}: {what}, not a folder")
            break
    others = False
    if path.is_dir():
        others = any(p.name != MARKER for p in path.iterdir())
        mine = owner(path)
        if others and mine != command and not force:
            whose = f"the output of `rarl-safe {mine}`" if mine else "not rarl-safe output"
            raise UsageError(
                f"{option} {path} is not empty and not the output of `rarl-safe {command}` "
                f"({whose}; it holds {_listing(path)}); choose another folder, or pass --force "
                "to write into it (files of the same names are replaced)")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=path)
        os.close(fd)
        os.unlink(probe)
        if not others or owner(path) == command:  # a forced foreign folder stays unmarked
            mark(path, command)
    except OSError as err:
        raise UsageError(f"{option} {path}: cannot be written ({err.strerror or err})") from None
    return path

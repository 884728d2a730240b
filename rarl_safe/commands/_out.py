"""An ``--out`` folder never overwrites someone else's files.

:func:`prepare_out` accepts a folder that does not exist yet (it creates it), an empty folder,
or one that this command wrote before (its resumable output, marked by :data:`MARKER`, a small
JSON file naming the command). Anything else is a :class:`~rarl_safe.commands._arguments.
UsageError` that says what is there, unless ``force`` (``--force``, added by
:func:`add_force_argument`). An ``--out`` that is a file, or a folder that cannot be created or
written, is a one-line error too. :func:`check_out` makes the same checks without creating
anything, for a command that validates its input before it writes (``replay``: a bad recording
leaves no folder behind), and :func:`mark` marks the folder afterwards.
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


def check_out(path: Path, command: str, *, force: bool = False, option: str = "--out") -> bool:
    """The checks of :func:`prepare_out`, creating nothing (for a command that validates its
    input first and writes later); True when the folder is new, empty or ``command``'s own, so
    that it may be marked as such (:func:`mark`) once written; False for a foreign folder
    accepted with ``force``."""
    path = Path(path)
    for above in (path, *path.parents):
        if above.exists():
            if not above.is_dir():
                what = "is a file" if above == path else f"is inside {above}, a file"
                raise UsageError(f"{option} {path}: {what}, not a folder")
            if not os.access(above, os.W_OK | os.X_OK):
                raise UsageError(f"{option} {path}: cannot be written (no write permission "
                                 f"on {above})")
            break
    if not path.is_dir() or not any(p.name != MARKER for p in path.iterdir()):
        return True
    mine = owner(path)
    if mine == command:
        return True
    if not force:
        whose = f"the output of `rarl-safe {mine}`" if mine else "not rarl-safe output"
        raise UsageError(
            f"{option} {path} is not empty and not the output of `rarl-safe {command}` "
            f"({whose}; it holds {_listing(path)}); choose another folder, or pass --force "
            "to write into it (files of the same names are replaced)")
    return False


def prepare_out(path: Path, command: str, *, force: bool = False, option: str = "--out") -> Path:
    """Check and create ``path`` as ``command``'s output folder, and mark it as such (a foreign
    folder accepted with ``force`` stays unmarked)."""
    path = Path(path)
    ours = check_out(path, command, force=force, option=option)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=path)
        os.close(fd)
        os.unlink(probe)
        if ours:
            mark(path, command)
    except OSError as err:
        raise UsageError(f"{option} {path}: cannot be written ({err.strerror or err})") from None
    return path

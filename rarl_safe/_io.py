"""Result files that cannot lie: atomic writes and strict JSON, shared by every command.

* Atomic: each file is written to a temporary name in its directory and moved into place with
  ``os.replace`` (atomic on POSIX within one filesystem), so a reader never sees half a file,
  whenever the writer is killed.
* Strict JSON: JSON has no NaN or infinity (Python's ``json`` writes bare ``NaN`` tokens that
  other readers reject). :func:`json_safe` turns every non-finite float into ``null`` and
  says where; :func:`write_json_atomic` then writes with ``allow_nan=False`` and, when it
  nulled anything in a mapping, records the reason under the key :data:`NULLS_KEY`
  (``{"evaluations/0/context_accuracy": "nan"}``: JSON-pointer paths, the value that was there).
* :func:`read_json` names the file (and the position) when it does not parse.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

#: Key of the record of nulled non-finite values in a JSON object written here.
NULLS_KEY = "non_finite_as_null"


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: Path, writer: Callable[[Path], None]) -> None:
    """Call ``writer(tmp_path)`` and move the result onto ``path``.

    The file gets the permissions an ordinary ``open(path, "w")`` would give (0666 less the
    umask): ``mkstemp`` creates it private (0600), which would hide results from other users.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.fchmod(fd, 0o666 & ~_umask())
    os.close(fd)
    try:
        writer(Path(tmp))
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    def writer(tmp: Path) -> None:
        tmp.write_text(text, encoding="utf-8")

    write_atomic(path, writer)


def json_safe(value: Any, nulled: dict[str, str] | None = None, where: str = "") -> Any:
    """``value`` with every non-finite float (numpy scalars and arrays included) as None;
    tuples become lists, numpy arrays lists, mapping keys strings. The JSON-pointer path of each
    nulled value goes into ``nulled`` (path -> "nan" / "inf" / "-inf")."""
    if hasattr(value, "tolist") and not isinstance(value, str | bytes):  # numpy scalar/array
        value = value.tolist()
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        if nulled is not None:
            nulled[where or "/"] = repr(value)
        return None
    if isinstance(value, Mapping):
        return {str(k): json_safe(v, nulled, f"{where}/{k}") for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v, nulled, f"{where}/{i}") for i, v in enumerate(value)]
    return value


def dumps_strict(data: Any, *, indent: int | None = 2) -> str:
    """JSON text of ``data`` that any reader parses: non-finite floats as null, their paths
    under :data:`NULLS_KEY` when ``data`` is a mapping."""
    nulled: dict[str, str] = {}
    clean = json_safe(data, nulled)
    if nulled and isinstance(clean, dict):
        clean[NULLS_KEY] = {**clean.get(NULLS_KEY, {}), **nulled}
    return json.dumps(clean, indent=indent, allow_nan=False)


def write_json_atomic(path: Path, data: Any, *, indent: int | None = 2) -> None:
    """Write ``data`` as strict JSON (:func:`dumps_strict`) atomically."""
    write_text_atomic(path, dumps_strict(data, indent=indent) + "\n")


class UnreadableFile(ValueError):
    """A file that should hold JSON does not; the message names it."""


def read_json(path: Path) -> Any:
    """The parsed JSON of ``path``; :class:`UnreadableFile` naming the file (and the line and
    column) when it cannot be read or parsed. ``NaN``/``Infinity`` tokens are refused: files
    written here never hold them."""
    path = Path(path)

    def refuse(token: str) -> Any:
        raise ValueError(f"non-finite number {token} (not JSON)")

    try:
        return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)
    except OSError as err:
        raise UnreadableFile(f"{path}: cannot be read ({err.strerror or err})") from None
    except UnicodeDecodeError as err:
        raise UnreadableFile(f"{path}: not UTF-8 text ({err.reason} at byte {err.start})") from None
    except json.JSONDecodeError as err:
        raise UnreadableFile(f"{path}: not valid JSON ({err.msg} at line {err.lineno}, "
                             f"column {err.colno})") from None
    except ValueError as err:
        raise UnreadableFile(f"{path}: not valid JSON ({err})") from None

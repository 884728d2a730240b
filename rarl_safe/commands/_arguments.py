"""Bad input is one line and exit status 2, never a traceback (every subcommand).

* :class:`OneLineParser`: the parser class of ``rarl-safe`` and (inherited) of every
  subcommand; a parse error prints ``rarl-safe shield: error: argument --steps: ...`` and
  exits 2.
* Argument types that refuse a value no run can use, naming it: :func:`positive_int`,
  :func:`non_negative_int`, :func:`finite_float`, :func:`positive_float`, :func:`share`,
  :func:`existing_file`.
* :func:`run_handler`: calls a subcommand's handler; a :class:`ValueError` (the library's
  "bad value" error, :class:`UsageError` included), :class:`OSError` (a file that cannot be
  read or written) or :class:`ImportError` (an optional dependency) becomes one line on stderr
  and exit 2, Ctrl-C exit 130 with one line.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn


class UsageError(ValueError):
    """Bad input to a command (the message names the option and the value)."""


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line (``prog: error: message``), exit 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def one_line(text: str) -> str:
    """``text`` on one line (inner line breaks as "; ")."""
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip())


def _number(text: str, kind: Callable[[str], Any], what: str) -> Any:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {what}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not {what} (not finite)")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (steps, vehicles, workers, episodes)."""
    value: int = _number(text, int, "an integer")
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 1")
    return value


def non_negative_int(text: str) -> int:
    """An integer >= 0 (seeds, retries)."""
    value: int = _number(text, int, "an integer")
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be an integer >= 0")
    return value


def finite_float(text: str) -> float:
    """Any finite number."""
    value: float = _number(text, float, "a number")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (durations, step lengths, timeouts)."""
    value = finite_float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a number > 0")
    return value


def share(text: str) -> float:
    """A fraction in [0, 1] (the AV share)."""
    value = finite_float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a share in [0, 1]")
    return value


def existing_file(text: str) -> Path:
    """A path to an existing regular file."""
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{text!r}: no such file")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{text!r}: not a file")
    return path


def run_handler(command: str, handler: Callable[[argparse.Namespace], int],
                args: argparse.Namespace) -> int:
    """``handler(args)`` with bad input as one line on stderr (exit 2), Ctrl-C as exit 130."""
    try:
        return int(handler(args))
    except KeyboardInterrupt:
        print(f"rarl-safe {command}: interrupted", file=sys.stderr)
        return 130
    except (ValueError, ImportError) as err:
        message = str(err)
    except OSError as err:  # a file that cannot be read or written: say which and why
        where = f"{err.filename}: " if err.filename else ""
        message = f"{where}{err.strerror or err}"
    print(f"rarl-safe {command}: error: {one_line(message)}", file=sys.stderr)
    return 2

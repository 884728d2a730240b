"""Progress of long commands with an estimated time left, shared by every subcommand.

:class:`StepProgress` counts units of one kind (steps, frames, rollouts): a tqdm bar on a
terminal, a plain line every ``every_s`` seconds elsewhere (CI, a log file). Standard library
only (tqdm is imported when a bar is drawn), so any layer may use it.
"""

from __future__ import annotations

import math
import sys
import time
from typing import IO, Any


def eta_s(elapsed_s: float, fraction_done: float) -> float:
    """Seconds left if the rest goes at the average pace so far (inf before any progress)."""
    if fraction_done <= 0.0:
        return math.inf
    if fraction_done >= 1.0:
        return 0.0
    return elapsed_s * (1.0 - fraction_done) / fraction_done


def format_duration(seconds: float) -> str:
    """``1h02m``, ``3m05s``, ``42s``, or ``?`` when unknown."""
    if not math.isfinite(seconds):
        return "?"
    s = round(seconds)
    if s >= 3600:
        return f"{s // 3600}h{(s % 3600) // 60:02d}m"
    if s >= 60:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s}s"


class StepProgress:
    """Progress of one long command: ``total`` units of ``unit`` (steps, frames, rollouts).

    A tqdm bar on a terminal, whose time left is the average pace so far (``smoothing=0``:
    every finished unit counts alike); elsewhere a line every ``every_s`` seconds. Use as a
    context manager; ``update(k)`` after ``k`` more units, ``note(text)`` for a phase that
    has no units (e.g. fitting after the rollouts).
    """

    def __init__(self, total: int, desc: str, unit: str, *, stream: IO[str] | None = None,
                 every_s: float = 30.0) -> None:
        self.total, self.desc, self.unit, self.n = total, desc, unit, 0
        self._stream = stream if stream is not None else sys.stderr
        self._every_s = every_s
        self._start = time.monotonic()
        self._last_line = self._start
        self._bar: Any = None
        if self._stream.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, file=self._stream,
                             smoothing=0.0)

    def __enter__(self) -> StepProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def line(self) -> str:
        elapsed = time.monotonic() - self._start
        left = eta_s(elapsed, self.n / self.total if self.total else 1.0)
        return (f"{self.desc}: {self.n}/{self.total} {self.unit}s, elapsed "
                f"{format_duration(elapsed)}, ETA {format_duration(left)}")

    def update(self, k: int = 1) -> None:
        self.n += k
        if self._bar is not None:
            self._bar.update(k)
            return
        now = time.monotonic()
        if now - self._last_line >= self._every_s:
            self._last_line = now
            print(self.line(), file=self._stream, flush=True)

    def set_total(self, total: int) -> None:
        """A better count of the units (e.g. once a resumed run says where it starts)."""
        self.total = total
        if self._bar is not None:
            self._bar.total = total
            self._bar.refresh()

    def note(self, text: str) -> None:
        if self._bar is not None:
            self._bar.write(text, file=self._stream)
        else:
            print(text, file=self._stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

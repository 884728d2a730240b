"""The sweep's progress display: runs done, running, failed, and the estimated time left.

On a terminal it is a tqdm bar whose position is the fraction of the sweep's environment steps
done (finished runs count fully, running ones by their reported steps); otherwise (CI, a log
file under nohup) a plain line every ``every_s`` seconds and at every change of the counts.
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


class SweepProgress:
    """Tracks and shows the state of a sweep of ``total`` runs to execute."""

    def __init__(
        self, total: int, *, skipped: int = 0, stream: IO[str] | None = None, every_s: float = 30.0
    ) -> None:
        self.total = total
        self.skipped = skipped
        self.done = 0
        self.failed = 0
        self.running: dict[str, float] = {}  # run id -> fraction of its env steps done
        self.retries = 0
        self._stream = stream if stream is not None else sys.stderr
        self._every_s = every_s
        self._start = time.monotonic()
        self._last_line = -math.inf
        self._last_counts: tuple[int, int, int] | None = None
        self._bar: Any = None
        if self._stream.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=1000, file=self._stream, unit="‰", bar_format="{l_bar}{bar}|")

    def fraction(self) -> float:
        """Share of the sweep's work done (runs finished or failed, plus running fractions)."""
        if self.total == 0:
            return 1.0
        return min(1.0, (self.done + self.failed + sum(self.running.values())) / self.total)

    def status_line(self) -> str:
        """The one-line summary shown to the user."""
        elapsed = time.monotonic() - self._start
        left = eta_s(elapsed, self.fraction())
        parts = [
            f"runs: {self.done}/{self.total} done",
            f"{len(self.running)} running",
            f"{self.failed} failed",
        ]
        if self.skipped:
            parts.append(f"{self.skipped} already finished (skipped)")
        if self.retries:
            parts.append(f"{self.retries} retried")
        parts.append(f"elapsed {format_duration(elapsed)}, ETA {format_duration(left)}")
        return ", ".join(parts)

    def update(self) -> None:
        """Redraw (bar) or print a line when due."""
        if self._bar is not None:
            self._bar.n = round(1000 * self.fraction())
            self._bar.set_description_str(self.status_line(), refresh=False)
            self._bar.refresh()
            return
        counts = (self.done, len(self.running), self.failed)
        now = time.monotonic()
        if counts != self._last_counts or now - self._last_line >= self._every_s:
            self._last_counts = counts
            self._last_line = now
            print(self.status_line(), file=self._stream, flush=True)

    def note(self, text: str) -> None:
        """A message that must not be overwritten by the bar (a failure, a retry)."""
        if self._bar is not None:
            self._bar.write(text, file=self._stream)
        else:
            print(text, file=self._stream, flush=True)

    def close(self) -> None:
        """Final line."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        print(self.status_line(), file=self._stream, flush=True)

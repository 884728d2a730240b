"""The sweep's progress display: runs done, running, failed, and the estimated time left
(:class:`StepProgress`, for any other long command, lives in :mod:`rarl_safe._progress`).

On a terminal it is a tqdm bar; otherwise (CI, a log file under nohup) a plain line every
``every_s`` seconds and at every change of the counts. The sweep's position is the fraction of
its environment steps done (finished runs count fully, running ones by their reported steps);
its time left, once a run has finished, comes from the finished runs' mean wall time (work of
the same kind) rather than from the fraction: a run's first minute (imports, SUMO start-up,
the first evaluation) reports few steps, which made the fraction-based estimate read hours
for a sweep of half an hour.
"""

from __future__ import annotations

import math
import sys
import time
from typing import IO, Any

from rarl_safe._progress import StepProgress, eta_s, format_duration

__all__ = ["StepProgress", "SweepProgress", "eta_s", "format_duration"]


class _Running(dict[str, float]):
    """run id -> fraction done, remembering when each run started and how long finished ones
    took (the sweep adds and pops entries; this keeps the clock)."""

    def __init__(self) -> None:
        super().__init__()
        self.started: dict[str, float] = {}
        self.durations: list[float] = []
        self.most = 0

    def __setitem__(self, run_id: str, fraction: float) -> None:
        if run_id not in self:
            self.started[run_id] = time.monotonic()
        super().__setitem__(run_id, fraction)
        self.most = max(self.most, len(self))

    def pop(self, run_id: str, *default: Any) -> Any:
        began = self.started.pop(run_id, None)
        if began is not None and run_id in self:
            self.durations.append(time.monotonic() - began)
        return super().pop(run_id, *default)


class SweepProgress:
    """Tracks and shows the state of a sweep of ``total`` runs to execute."""

    def __init__(
        self, total: int, *, skipped: int = 0, stream: IO[str] | None = None, every_s: float = 30.0
    ) -> None:
        self.total = total
        self.skipped = skipped
        self.done = 0
        self.failed = 0
        self.running: dict[str, float] = _Running()  # run id -> fraction of its env steps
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

    def eta_s(self) -> float:
        """Seconds left: from the finished runs' mean wall time once one has finished (each
        running run needs the mean less its age, each queued one the mean, over as many
        workers as ran at once), before that from the fraction of env steps done."""
        running = self.running
        now = time.monotonic()
        if isinstance(running, _Running) and running.durations:
            per_run = sum(running.durations) / len(running.durations)
            queued = max(self.total - self.done - self.failed - len(running), 0)
            left = sum(max(per_run - (now - running.started.get(r, now)), 0.0)
                       for r in running) + queued * per_run
            return left / max(running.most, 1)
        return eta_s(now - self._start, self.fraction())

    def status_line(self) -> str:
        """The one-line summary shown to the user."""
        elapsed = time.monotonic() - self._start
        left = self.eta_s()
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

"""Time left of the sweep (from finished runs' wall time) and of one long command."""

from __future__ import annotations

import io

import pytest

from rarl_safe import _progress
from rarl_safe.experiments import progress as sweep_progress
from rarl_safe.experiments.progress import StepProgress, SweepProgress


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> Clock:
    c = Clock()
    monkeypatch.setattr(sweep_progress.time, "monotonic", c)
    monkeypatch.setattr(_progress.time, "monotonic", c)
    return c


def test_sweep_eta_from_finished_runs(clock: Clock) -> None:
    p = SweepProgress(6, stream=io.StringIO())
    p.running["a"] = 0.0
    p.running["b"] = 0.0  # two workers
    clock.now += 100.0
    p.running["a"] = 0.05  # a slow start: the fraction alone would say ~1 h left
    assert p.eta_s() > 3000
    clock.now += 500.0  # run a took 600 s
    p.running.pop("a")
    p.done += 1
    p.running["c"] = 0.0
    # b is 600 s old (0 s left at 600 s per run), c new (600 s), 3 queued (1800 s); 2 workers
    assert p.eta_s() == pytest.approx((0 + 600 + 3 * 600) / 2)
    assert "ETA 20m00s" in p.status_line()


def test_step_progress_prints_lines_with_eta_off_a_terminal(clock: Clock) -> None:
    out = io.StringIO()
    with StepProgress(100, "render", "frame", stream=out, every_s=10.0) as bar:
        bar.update(10)  # not yet due
        clock.now += 20.0
        bar.update(15)
    assert out.getvalue() == "render: 25/100 frames, elapsed 20s, ETA 1m00s\n"

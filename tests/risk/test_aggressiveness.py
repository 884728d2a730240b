"""The IDM grid posterior recovers a simulated driver's parameters and ranks aggressiveness."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.risk import AggressivenessConfig
from rarl_safe.risk.aggressiveness import AggressivenessTracker


def drive(tracker: AggressivenessTracker, headway_s: float, max_accel_mps2: float,
          rng: np.random.Generator, steps: int = 150) -> None:
    """One IDM driver (v0 = 26 m/s) behind a leader whose speed oscillates; the tracker sees
    noisy accelerations, each the answer to the previous step's state."""
    truth = AggressivenessTracker(AggressivenessConfig(
        time_headway_grid_s=(headway_s, headway_s + 1.0),
        max_accel_grid_mps2=(max_accel_mps2, max_accel_mps2 + 1.0),
        desired_speed_grid_mps=(26.0, 27.0)))
    speed, gap, dt = 15.0, 30.0, 0.1
    accel = 0.0
    for t in range(steps):
        leader = 15.0 + 5.0 * np.sin(0.05 * t)
        closing = np.array([speed - leader])
        tracker.update(["h"], np.array([speed]), np.array([accel]), closing, np.array([gap]),
                       np.array([True]))
        exact = truth.predicted_accel_mps2(np.array([speed]), closing, np.array([gap]),
                                           np.array([True]))[0, 0]
        accel = float(exact + 0.3 * rng.standard_normal())
        gap = max(gap + (leader - speed) * dt, 1.0)
        speed = max(speed + accel * dt, 0.0)


def test_posterior_recovers_parameters_and_ranks_drivers() -> None:
    rng = np.random.default_rng(3)
    bold, timid = (AggressivenessTracker(AggressivenessConfig()) for _ in range(2))
    drive(bold, 0.6, 2.8, rng)
    drive(timid, 2.0, 1.2, rng)
    bold_mean, timid_mean = bold.mean_parameters(), timid.mean_parameters()
    assert bold_mean["time_headway_s"][0] == pytest.approx(0.6, abs=0.3)
    assert timid_mean["time_headway_s"][0] == pytest.approx(2.0, abs=0.4)
    assert bold_mean["max_accel_mps2"][0] > timid_mean["max_accel_mps2"][0]
    assert bold.scores()[0] > 0.7 > 0.3 > timid.scores()[0]
    assert np.isfinite(bold.log_posterior).all()


def test_state_follows_ids() -> None:
    tracker = AggressivenessTracker(AggressivenessConfig())
    drive(tracker, 0.6, 2.8, np.random.default_rng(0), steps=60)
    learned = tracker.scores()[0]
    one = np.ones(2)
    scores = tracker.update(["new", "h"], 10 * one, 0 * one, 0 * one, 20 * one,
                            np.array([False, True]))
    assert scores[0] == pytest.approx(tracker.grid_score.mean())  # a new id starts at the prior
    assert abs(scores[1] - learned) < 0.1  # 'h' kept its posterior (one more step absorbed)

"""Closed-form checks of the barrier, the kinematics and the row linearisation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rarl_safe.shield import RiskSchedule, ShieldConfig
from rarl_safe.shield.barrier import (
    actuation_interval,
    barrier_m,
    next_barrier_exact,
    required_gap_m,
    step_exact,
)

CFG = ShieldConfig(dt_s=0.1, accel_min_mps2=-6.0, accel_max_mps2=2.5, leader_brake_mps2=8.0)


def test_required_gap_by_hand() -> None:
    # r = 0: d0 = 2, tau = 0.5; v = 20, u = 10: 20^2/12 - 10^2/16 = 33.333 - 6.25
    expected = 2.0 + 0.5 * 20.0 + (400.0 / 12.0 - 100.0 / 16.0)
    assert required_gap_m(20.0, 10.0, 0.0, CFG) == pytest.approx(expected)
    # r = 1: d0 = 5, tau = 1.5; leader much faster: the braking term is clipped at 0
    assert required_gap_m(10.0, 30.0, 1.0, CFG) == pytest.approx(5.0 + 15.0)
    # stationary obstacle at v = 0: just the standstill gap
    assert required_gap_m(0.0, 0.0, 0.5, CFG) == pytest.approx(3.5)


def test_margins_grow_with_risk() -> None:
    risks = np.linspace(0.0, 1.0, 11)
    gaps = required_gap_m(15.0, 12.0, risks, CFG)
    assert np.all(np.diff(gaps) > 0.0)
    assert np.all(np.diff(CFG.risk.decay(risks)) < 0.0)


def test_step_exact_closed_form() -> None:
    v_next, dist = step_exact(np.array([10.0, 0.3, 0.0]), np.array([-2.0, -6.0, 1.0]), 0.1)
    np.testing.assert_allclose(v_next, [9.8, 0.0, 0.1])
    np.testing.assert_allclose(dist, [10 * 0.1 - 0.5 * 2 * 0.01, 0.3**2 / 12.0, 0.5 * 0.01])


def test_actuation_interval_keeps_speed_nonnegative_and_below_limit() -> None:
    v = np.array([0.0, 0.2, 20.0, 39.9, 45.0])
    a_lo, a_hi = actuation_interval(v, CFG)
    np.testing.assert_allclose(a_lo, [0.0, -2.0, -6.0, -6.0, -6.0])
    np.testing.assert_allclose(a_hi, [2.5, 2.5, 2.5, 1.0, -6.0])


def test_config_rejects_unsafe_or_unknown_settings() -> None:
    with pytest.raises(ValueError, match="leader_brake_mps2"):
        ShieldConfig(accel_min_mps2=-7.0, leader_brake_mps2=6.0)
    with pytest.raises(ValueError, match="dt_s / 2"):
        ShieldConfig(dt_s=0.2, risk=RiskSchedule(response_time_s=(0.05, 1.0)))
    with pytest.raises(ValueError, match="unknown key"):
        ShieldConfig.from_dict({"dt": 0.1})
    cfg = ShieldConfig.from_dict({"dt_s": 0.05, "risk": {"standstill_gap_m": [1.0, 4.0]}})
    assert cfg.risk.standstill_gap_m == (1.0, 4.0)


states = st.tuples(
    st.floats(0.0, 40.0),  # follower speed
    st.floats(0.0, 40.0),  # leader speed (0 = obstacle or stopped)
    st.floats(0.0, 1.0),  # risk
    st.floats(0.0, 50.0),  # slack above the required gap
)


@given(states)
@settings(max_examples=400, deadline=None)
def test_fallback_keeps_barrier_against_worst_leader(state: tuple[float, ...]) -> None:
    """Maximum braking keeps h non-decreasing from any safe state (the fallback lemma)."""
    v, u, r, slack = state
    gap = float(required_gap_m(v, u, r, CFG)) + slack
    h = float(barrier_m(gap, v, u, r, CFG))
    a_lo, _ = actuation_interval(np.array([v]), CFG)
    h_next = float(next_barrier_exact(gap, v, u, a_lo[0], -CFG.leader_brake, r, CFG))
    assert h_next >= h - 1e-9
    assert gap > 0.0

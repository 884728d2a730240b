"""Comfort bound: the ego's braking in front of a human follower after a lane change."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rarl_safe.shield import LateralRelations, Reason, Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import actuation_interval
from rarl_safe.shield.comfort import (
    comfort_barrier_m,
    comfort_bounds,
    comfort_next_barrier_m,
)
from tests.shield.test_properties import _condition_margin

CFG = ShieldConfig()
QP_ONLY = ShieldConfig(closed_form=False)
seeds = st.integers(0, 2**32 - 1)


def _promise(h: np.ndarray, at_rec: np.ndarray, risk: np.ndarray) -> np.ndarray:
    """What the comfort row promises for h_c(x_next)."""
    return np.where(h >= 0.0, (1.0 - CFG.risk.decay(risk)) * h, np.minimum(0.0, at_rec))


def _a_rec(speed: np.ndarray, risk: np.ndarray) -> np.ndarray:
    a_lo, a_hi = actuation_interval(speed, CFG)
    return np.minimum(np.maximum(-CFG.risk.comfort_brake(risk), a_lo), a_hi)


@given(seed=seeds)
@settings(max_examples=300, deadline=None)
def test_braking_at_comfort_keeps_the_comfort_barrier(seed: int) -> None:
    """The fallback lemma with B_F = B_L = b_c: on the comfort safe set, the ego braking at
    comfort (the follower too) never lowers h_c, so the bound never exceeds it."""
    rng = np.random.default_rng(seed)
    k = 64
    v, u = rng.uniform(0.0, 40.0, k), rng.uniform(0.0, 40.0, k)
    v[rng.random(k) < 0.1] = 0.0
    u[rng.random(k) < 0.1] = 0.0
    r = rng.uniform(0.0, 1.0, k)
    h0 = comfort_barrier_m(np.zeros(k), v, u, r, CFG)  # -d_safe_c
    gap = np.maximum(-h0 + rng.exponential(5.0, k) * (rng.random(k) < 0.8), 0.0)
    h = comfort_barrier_m(gap, v, u, r, CFG)
    a_rec = _a_rec(u, r)
    h_next = comfort_next_barrier_m(gap, v, u, a_rec, r, CFG)
    safe = h >= 0.0
    assert np.all(h_next[safe] >= h[safe] - 1e-9)


def _comfort_scene(rng: np.random.Generator) -> tuple[Scene, np.ndarray, np.ndarray]:
    """Controlled egos, each with a human follower in a comfort relation, some with own
    leaders (controlled or not) and stop lines ahead, some coupled to controlled followers."""
    n_ego = int(rng.integers(1, 5))
    speed: list[float] = []
    ctrl: list[bool] = []
    pairs: list[tuple[int, int]] = []
    gaps: list[float] = []
    comfort: list[bool] = []
    risk: list[float] = []
    egos: list[int] = []
    for _ in range(n_ego):
        e = len(speed)
        egos.append(e)
        speed.append(float(rng.uniform(0.0, 35.0)))
        ctrl.append(True)
        risk.append(float(rng.uniform(0.0, 1.0)))
        f = len(speed)
        speed.append(float(rng.uniform(0.0, 35.0)))
        ctrl.append(False)
        risk.append(0.0)
        need = -float(comfort_barrier_m(0.0, speed[f], speed[e], risk[e], CFG))
        pairs.append((f, e))
        gaps.append(max(need + float(rng.normal(3.0, 6.0)), 0.0))
        comfort.append(True)
        if rng.random() < 0.5:  # an obstacle ahead of the ego
            pairs.append((e, -1))
            gaps.append(float(rng.uniform(0.0, 120.0)))
            comfort.append(False)
        if rng.random() < 0.4:  # a controlled follower of the ego in another relation
            c = len(speed)
            speed.append(float(rng.uniform(0.0, 35.0)))
            ctrl.append(True)
            risk.append(float(rng.uniform(0.0, 1.0)))
            pairs.append((c, e))
            gaps.append(float(rng.uniform(5.0, 150.0)))
            comfort.append(False)
    if n_ego > 1 and rng.random() < 0.5:  # the first ego follows the last one
        pairs.append((egos[0], egos[-1]))
        gaps.append(float(rng.uniform(5.0, 150.0)))
        comfort.append(False)
    scene = Scene(speed, ctrl, pairs, gaps, comfort=comfort)
    proposal = rng.uniform(-8.0, 3.0, len(speed))
    return scene, proposal, np.array(risk)


@given(seed=seeds)
@settings(max_examples=150, deadline=None)
def test_comfort_bound_is_kept_unless_own_safety_needs_more(seed: int) -> None:
    scene, proposal, risk = _comfort_scene(np.random.default_rng(seed))
    out = Shield(CFG).filter(scene, accel_mps2=proposal, risk=risk)
    assert not out.fallback.any()
    # Own barrier rows hold as before.
    assert np.all(_condition_margin(scene, out, risk, CFG) >= -1e-6)
    assert out.comfort is not None
    cb = out.comfort
    k, e = cb.pair, cb.vehicle
    f = scene.pairs[k, 0]
    v, u, g = scene.speed_mps[f], scene.speed_mps[e], scene.gap_m[k]
    # The bound never asks for more than braking at comfort.
    assert np.all(cb.bound_mps2 <= _a_rec(u, risk[e]) + 1e-9)
    h = comfort_barrier_m(g, v, u, risk[e], CFG)
    at_rec = comfort_next_barrier_m(g, v, u, _a_rec(u, risk[e]), risk[e], CFG)
    h_next = comfort_next_barrier_m(g, v, u, out.accel_mps2[e], risk[e], CFG)
    kept = h_next >= _promise(h, at_rec, risk[e]) - 1e-6
    overridden = out.comfort_overridden[e]
    assert np.all(kept | overridden)
    # Overridden only where the ego's own rows are binding (own safety wins).
    rows = out.rows
    assert rows is not None
    slack = -rows.violation(out.accel_mps2)
    for i in np.unique(e[overridden]):
        assert np.any(slack[rows.follower == i] <= 1e-6), "overridden without a binding row"
        assert out.reason[i] == Reason.COMFORT_OVERRIDDEN
    # No speed-up beyond the comfort bound: nobody ends above max(proposal, bound).
    a_lo, a_hi = actuation_interval(scene.speed_mps, CFG)
    clipped = np.clip(proposal, a_lo, a_hi)
    cap = np.fmax(clipped, out.comfort_bound_mps2)
    assert np.all(out.accel_mps2[scene.controlled] <= cap[scene.controlled] + 1e-9)


@given(seed=seeds)
@settings(max_examples=60, deadline=None)
def test_closed_form_with_comfort_equals_the_qp(seed: int) -> None:
    """The closed form where it is used must be the QP's optimum (docs/constraints/comfort.md)."""
    scene, proposal, risk = _comfort_scene(np.random.default_rng(seed))
    fast = Shield(CFG).filter(scene, accel_mps2=proposal, risk=risk)
    slow = Shield(QP_ONLY, backend="clarabel").filter(scene, accel_mps2=proposal, risk=risk)
    np.testing.assert_allclose(fast.accel_mps2, slow.accel_mps2, atol=1e-4)


def test_ego_may_not_brake_check_its_new_human_follower() -> None:
    # Ego 1 changes left in front of human 0 (14 m behind, both 20 m/s): admitted, and the
    # added relation (0, 1) is a comfort relation.
    lateral = LateralRelations([[1, 0]], [1], [-1], [14.0], [[False, False], [True, True]])
    scene = Scene([20.0, 20.0], [False, True], np.zeros((0, 2)), [], lateral=lateral)
    shield = Shield(CFG)
    out = shield.filter(scene, accel_mps2=[0.0, 0.0], risk=[0.0, 0.0], lane_change=[0, 1])
    assert out.lane_change[1] == 1
    assert out.scene.pairs.tolist() == [[0, 1]] and out.scene.comfort.tolist() == [True]
    assert out.comfort is not None and out.accel_mps2[1] == 0.0  # the bound is not binding
    # Right after the change (the bridge flags the relation while the window lasts) the ego
    # proposes maximum braking: the comfort bound keeps it gentler.
    after = Scene([20.0, 20.0], [False, True], [[0, 1]], [14.0], comfort=[True])
    again = shield.filter(after, accel_mps2=[0.0, -6.0], risk=[0.0, 0.0])
    bound = float(again.comfort_bound_mps2[1])
    assert -6.0 < bound <= -CFG.risk.comfort_brake(0.0) + 1e-9
    assert again.accel_mps2[1] == pytest.approx(bound)
    assert again.reason[1] == Reason.COMFORT and again.binding_pair[1] == 0
    assert again.intervened[1] and not again.fallback.any()
    assert "comfort bound" in " ".join(again.explain())
    h = comfort_barrier_m(14.0, 20.0, 20.0, 0.0, CFG)
    h_next = comfort_next_barrier_m(14.0, 20.0, 20.0, again.accel_mps2[1], 0.0, CFG)
    assert h_next >= (1.0 - CFG.risk.decay(0.0)) * h - 1e-9
    # Without the comfort relation the ego brakes at -6, leaving the follower to brake hard.
    plain = shield.filter(
        Scene([20.0, 20.0], [False, True], [[0, 1]], [14.0]), accel_mps2=[0.0, -6.0],
        risk=[0.0, 0.0],
    )
    assert plain.accel_mps2[1] == -6.0 and plain.comfort is None
    assert comfort_next_barrier_m(14.0, 20.0, 20.0, -6.0, 0.0, CFG) < (
        1.0 - CFG.risk.decay(0.0)
    ) * h


def test_own_leader_wins_over_the_follower_comfort() -> None:
    # A stop line 30 m ahead of ego 1 at 20 m/s: it must brake hard whatever the follower.
    scene = Scene(
        [20.0, 20.0], [False, True], [[0, 1], [1, -1]], [30.0, 30.0], comfort=[True, False]
    )
    out = Shield(CFG).filter(scene, accel_mps2=[0.0, 0.0], risk=[0.0, 0.5])
    assert out.accel_mps2[1] < out.comfort_bound_mps2[1]
    assert out.comfort_overridden[1] and out.reason[1] == Reason.COMFORT_OVERRIDDEN
    assert not out.fallback.any()
    assert np.all(_condition_margin(scene, out, np.array([0.0, 0.5]), CFG) >= -1e-6)
    assert "own safety wins" in " ".join(out.explain())


def test_controlled_follower_of_a_raised_ego_goes_to_the_qp() -> None:
    # Ego 1 is raised by its human follower 0 and leads controlled vehicle 2 closely.
    scene = Scene(
        [20.0, 20.0, 24.0],
        [False, True, True],
        [[0, 1], [2, 1]],
        [14.0, 30.0],
        comfort=[True, False],
    )
    out = Shield(CFG).filter(scene, accel_mps2=[0.0, -6.0, 2.5], risk=[0.0, 0.0, 0.0])
    assert out.status == "qp"
    assert out.accel_mps2[1] >= out.comfort_bound_mps2[1] - 1e-6
    assert np.all(_condition_margin(scene, out, np.zeros(3), CFG) >= -1e-6)


def test_comfort_flags_are_validated_and_carried() -> None:
    with pytest.raises(ValueError, match=r"Scene\.comfort"):
        Scene([1.0, 1.0], [False, True], [[0, 1]], [10.0], comfort=[True, False])
    scene = Scene([1.0, 1.0], [False, True], [[0, 1]], [10.0], comfort=[True])
    more = scene.with_relations([[1, -1]], [5.0])
    assert more.comfort.tolist() == [True, False]
    # A comfort flag on a controlled follower or an obstacle relation is ignored.
    other = Scene([1.0, 1.0], [True, True], [[0, 1], [1, -1]], [10.0, 9.0], comfort=[True, True])
    a_lo, a_hi = actuation_interval(other.speed_mps, CFG)
    assert comfort_bounds(other, np.zeros(2), a_lo, a_hi, CFG) is None


def test_predictive_shield_keeps_the_comfort_bound() -> None:
    pytest.importorskip("casadi")
    # Ego 1 proposes maximum braking in front of human 0; a stop line far ahead gives rows.
    scene = Scene(
        [20.0, 20.0], [False, True], [[0, 1], [1, -1]], [14.0, 150.0], comfort=[True, False]
    )
    one = Shield(CFG).filter(scene, accel_mps2=[0.0, -6.0], risk=[0.0, 0.0])
    from rarl_safe.shield.mpc import MPCConfig

    mpc = Shield(CFG, mode="mpc", mpc=MPCConfig(horizon_steps=4))
    out = mpc.filter(scene, accel_mps2=[0.0, -6.0], risk=[0.0, 0.0])
    assert one.reason[1] == Reason.COMFORT
    assert out.accel_mps2[1] >= one.comfort_bound_mps2[1] - 1e-9

"""Hypothesis properties of Shield.filter on random scenes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rarl_safe.shield import Reason, Scene, Shield, ShieldConfig, ShieldResult
from rarl_safe.shield.barrier import actuation_interval, next_barrier_exact
from solvers import available_backends
from tests.shield.scenes import random_scene

CFG = ShieldConfig(dt_s=0.1, accel_min_mps2=-6.0, accel_max_mps2=2.5)
QP_ONLY = ShieldConfig(dt_s=0.1, accel_min_mps2=-6.0, accel_max_mps2=2.5, closed_form=False)
SPEEDUP = ShieldConfig(dt_s=0.1, accel_min_mps2=-6.0, accel_max_mps2=2.5, allow_speedup=True)
BACKENDS = [name for name, info in available_backends().items() if info.status == "available"]
seeds = st.integers(0, 2**32 - 1)


def _condition_margin(
    scene: Scene, out: ShieldResult, risk: np.ndarray, cfg: ShieldConfig
) -> np.ndarray:
    """h(x_next) minus what the shield promises, by exact kinematics, per relation."""
    f, leader = scene.pairs[:, 0], scene.pairs[:, 1]
    keep = scene.controlled[f]
    f, leader = f[keep], leader[keep]
    v = scene.speed_mps[f]
    u = np.where(leader >= 0, scene.speed_mps[np.maximum(leader, 0)], 0.0)
    lead_ctrl = (leader >= 0) & scene.controlled[np.maximum(leader, 0)]
    a_lead = np.where(lead_ctrl, out.accel_mps2[np.maximum(leader, 0)], -cfg.leader_brake)
    gap = scene.gap_m[keep]
    h = out.barrier_m[keep]
    gamma = cfg.risk.decay(risk[f])
    h_next = next_barrier_exact(gap, v, u, out.accel_mps2[f], a_lead, risk[f], cfg)
    a_lo, _ = actuation_interval(scene.speed_mps, cfg)
    a_lead_fb = np.where(lead_ctrl, a_lo[np.maximum(leader, 0)], -cfg.leader_brake)
    h_fb = next_barrier_exact(gap, v, u, a_lo[f], a_lead_fb, risk[f], cfg)
    promise = np.where(h >= 0.0, (1.0 - gamma) * h, np.minimum(0.0, h_fb))
    return h_next - promise


@pytest.mark.parametrize("backend", ["osqp"])
@given(seed=seeds)
@settings(max_examples=150, deadline=None)
def test_barrier_condition_bounds_and_no_nan(backend: str, seed: int) -> None:
    scene, proposal, risk = random_scene(np.random.default_rng(seed), CFG)
    out = Shield(CFG, backend=backend).filter(scene, accel_mps2=proposal, risk=risk)
    a_lo, a_hi = actuation_interval(scene.speed_mps, CFG)
    ctrl = scene.controlled
    assert np.all(np.isfinite(out.accel_mps2))
    assert np.all(out.accel_mps2[ctrl] >= a_lo[ctrl] - 1e-12)
    assert np.all(out.accel_mps2[ctrl] <= a_hi[ctrl] + 1e-12)
    assert np.all(out.accel_mps2[~ctrl] == 0.0)
    assert np.all(_condition_margin(scene, out, risk, CFG) >= -1e-6)
    # No speed-up by default: nobody is commanded above its clipped proposal.
    assert np.all(out.accel_mps2[ctrl] <= np.clip(proposal, a_lo, a_hi)[ctrl] + 1e-9)
    assert not np.any(out.fallback), "the QP must be feasible on these scenes"


@given(seed=seeds)
@settings(max_examples=100, deadline=None)
def test_safe_proposal_returned_unchanged(seed: int) -> None:
    rng = np.random.default_rng(seed)
    scene, _, risk = random_scene(rng, CFG, unsafe_share=0.0)
    a_lo, _ = actuation_interval(scene.speed_mps, CFG)
    shield = Shield(CFG)
    # The joint fallback is always safe; anything the shield returns is safe, too.
    safe = shield.filter(scene, accel_mps2=a_lo, risk=risk)
    assert safe.status == "unchanged" and not safe.intervened.any()
    first = shield.filter(scene, accel_mps2=rng.uniform(-6.0, 2.5, scene.n_vehicles), risk=risk)
    again = shield.filter(scene, accel_mps2=first.accel_mps2, risk=risk)
    assert again.status == "unchanged"
    np.testing.assert_array_equal(again.accel_mps2, first.accel_mps2)
    assert not again.intervened.any()


@given(seed=seeds)
@settings(max_examples=100, deadline=None)
def test_closed_form_equals_qp(seed: int) -> None:
    scene, proposal, risk = random_scene(np.random.default_rng(seed), CFG)
    fast = Shield(CFG).filter(scene, accel_mps2=proposal, risk=risk)
    slow = Shield(QP_ONLY).filter(scene, accel_mps2=proposal, risk=risk)
    np.testing.assert_allclose(fast.accel_mps2, slow.accel_mps2, atol=1e-5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_every_backend_gives_the_same_accelerations(backend: str) -> None:
    """Without speed-up the closed form is exact: every backend's QP must match it."""
    rng = np.random.default_rng(7)
    exact = Shield(CFG)
    shield = Shield(QP_ONLY, backend=backend)
    solved = 0
    for _ in range(40):
        scene, proposal, risk = random_scene(rng, CFG)
        expect = exact.filter(scene, accel_mps2=proposal, risk=risk)
        got = shield.filter(scene, accel_mps2=proposal, risk=risk)
        np.testing.assert_allclose(got.accel_mps2, expect.accel_mps2, atol=1e-5)
        assert not got.fallback.any()
        solved += got.status == "qp"
    assert solved > 20, "the sample must exercise the joint QP"


@pytest.mark.parametrize("backend", BACKENDS)
def test_every_backend_agrees_with_speedup(backend: str) -> None:
    """With speed-up only a QP solves it: every backend matches the cvxpy reference."""
    rng = np.random.default_rng(11)
    reference = Shield(SPEEDUP, backend="cvxpy")
    shield = Shield(SPEEDUP, backend=backend)
    for _ in range(30):
        scene, proposal, risk = random_scene(rng, CFG)
        expect = reference.filter(scene, accel_mps2=proposal, risk=risk)
        got = shield.filter(scene, accel_mps2=proposal, risk=risk)
        np.testing.assert_allclose(got.accel_mps2, expect.accel_mps2, atol=1e-5)


@given(seed=seeds)
@settings(max_examples=60, deadline=None)
def test_hybrid_closed_form_equals_full_qp_with_speedup(seed: int) -> None:
    scene, proposal, risk = random_scene(np.random.default_rng(seed), CFG)
    hybrid = Shield(SPEEDUP).filter(scene, accel_mps2=proposal, risk=risk)
    full_cfg = ShieldConfig(
        dt_s=0.1, accel_min_mps2=-6.0, accel_max_mps2=2.5, allow_speedup=True, closed_form=False
    )
    full = Shield(full_cfg).filter(scene, accel_mps2=proposal, risk=risk)
    np.testing.assert_allclose(hybrid.accel_mps2, full.accel_mps2, atol=1e-5)
    assert np.all(_condition_margin(scene, hybrid, risk, CFG) >= -1e-6)


def _greatest_fixed_point(scene: Scene, proposal: np.ndarray, risk: np.ndarray) -> np.ndarray:
    """Without speed-up the optimum is the largest feasible point: iterate down to it."""
    from rarl_safe.shield.barrier import build_rows, joint_relations

    a_lo, a_hi = actuation_interval(scene.speed_mps, CFG)
    rows = build_rows(scene, risk, a_lo, a_hi, joint_relations(scene), CFG).rows
    a = np.where(scene.controlled, np.clip(proposal, a_lo, a_hi), 0.0)
    for _ in range(10_000):
        lead = np.where(rows.leader >= 0, a[np.maximum(rows.leader, 0)], 0.0)
        limit = a.copy()
        np.minimum.at(limit, rows.follower, rows.bound + rows.kappa * lead)
        new = np.where(scene.controlled, np.maximum(limit, a_lo), 0.0)
        if np.max(np.abs(new - a), initial=0.0) < 1e-12:
            break
        a = new
    return a


@given(seed=seeds)
@settings(max_examples=60, deadline=None)
def test_qp_without_speedup_is_the_greatest_feasible_point(seed: int) -> None:
    scene, proposal, risk = random_scene(np.random.default_rng(seed), CFG)
    out = Shield(CFG).filter(scene, accel_mps2=proposal, risk=risk)
    np.testing.assert_allclose(
        out.accel_mps2, _greatest_fixed_point(scene, proposal, risk), atol=1e-5
    )


def test_speedup_option_raises_a_leader_to_make_room() -> None:
    # Controlled leader 0 proposes hard braking; its controlled follower 1 is close behind.
    scene = Scene([20.0, 20.0], [True, True], [[1, 0]], [22.0])
    proposal, risk = np.array([-5.0, 0.0]), np.zeros(2)
    plain = Shield(CFG).filter(scene, accel_mps2=proposal, risk=risk)
    cfg = ShieldConfig(dt_s=0.1, accel_min_mps2=-6.0, accel_max_mps2=2.5, allow_speedup=True)
    joint = Shield(cfg).filter(scene, accel_mps2=proposal, risk=risk)
    assert plain.accel_mps2[0] == pytest.approx(-5.0)
    assert joint.accel_mps2[0] > -5.0 + 1e-3
    assert joint.reason[0] == Reason.SPEEDUP
    assert joint.accel_mps2[1] > plain.accel_mps2[1]


def test_recovering_vehicle_brakes_and_is_reported() -> None:
    # A human cut in 3 m ahead at equal speed: far inside the margin.
    scene = Scene([25.0, 25.0], [False, True], [[1, 0]], [3.0])
    out = Shield(CFG).filter(scene, accel_mps2=np.array([0.0, 1.0]), risk=np.array([0.0, 0.5]))
    assert out.recovering[1] and out.barrier_m[0] < 0.0
    assert out.accel_mps2[1] == pytest.approx(CFG.accel_min_mps2)
    assert out.reason[1] == Reason.RECOVERING and not out.fallback[1]
    assert "recovering" in out.explain()[0]

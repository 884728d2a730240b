"""The predictive shield: its first action keeps h(x_1) >= 0 (or, with the option off, the
one-step rows); closed loop against the one-step shield."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import (
    actuation_interval,
    build_rows,
    joint_relations,
    next_barrier_exact,
)
from rarl_safe.shield.mpc import MPCConfig, PredictiveShield
from rarl_safe.shielded_sumo.platoon import PlatoonConfig, PlatoonWorld, proxy_risk
from tests.shield.scenes import random_scene

pytest.importorskip("casadi")

CFG = ShieldConfig()
MPC = MPCConfig(horizon_steps=6)  # short horizon: the property tests build many patterns
MPC_DECAY = dataclasses.replace(MPC, invariant_horizon=False)
CFG_GAMMA_1 = dataclasses.replace(CFG, risk=dataclasses.replace(CFG.risk, decay_rate=(1.0, 1.0)))


@pytest.fixture(scope="module")
def shields() -> tuple[Shield, PredictiveShield]:
    return Shield(CFG), PredictiveShield(CFG, MPC_DECAY)


def _assert_admissible(scene: Scene, accel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Finite, inside the actuation interval, 0 for uncontrolled vehicles; returns it."""
    assert np.all(np.isfinite(accel))
    a_lo, a_hi = actuation_interval(scene.speed_mps, CFG)
    ctrl = scene.controlled
    assert np.all(accel[ctrl] >= a_lo[ctrl] - 1e-12)
    assert np.all(accel[ctrl] <= a_hi[ctrl] + 1e-12)
    assert np.all(accel[~ctrl] == 0.0)
    return a_lo, a_hi


def test_first_action_keeps_h_next_non_negative() -> None:
    """Default (invariant horizon): the first action satisfies the linear rows with decay rate
    1, and by exact kinematics against worst-case leaders every safe relation stays safe."""
    mpc = PredictiveShield(CFG, MPC)
    assert MPC.invariant_horizon and mpc.gate_config.risk.decay_rate == (1.0, 1.0)
    rng = np.random.default_rng(11)
    solved = 0
    for _ in range(30):
        scene, proposal, risk = random_scene(rng, CFG, n_max=6)
        out = mpc.filter(scene, accel_mps2=proposal, risk=risk)
        a = out.accel_mps2
        a_lo, a_hi = _assert_admissible(scene, a)
        ctrl = scene.controlled
        rowset = build_rows(scene, out.risk, a_lo, a_hi, joint_relations(scene), CFG_GAMMA_1)
        if rowset.rows.size:
            assert rowset.rows.violation(a).max() <= CFG.check_tol_mps2
        k = rowset.active_pair
        f, lead = scene.pairs[k, 0], scene.pairs[k, 1]
        u = np.where(lead >= 0, scene.speed_mps[np.maximum(lead, 0)], 0.0)
        # Worst case: an uncontrolled leader brakes at B_L; a controlled one does what it got.
        lead_ctrl = (lead >= 0) & ctrl[np.maximum(lead, 0)]
        a_l = np.where(lead_ctrl, a[np.maximum(lead, 0)], -CFG.leader_brake)
        h1 = next_barrier_exact(scene.gap_m[k], scene.speed_mps[f], u, a[f], a_l, out.risk[f], CFG)
        safe = rowset.barrier_active_m >= 0.0
        assert np.all(h1[safe] >= -1e-7)
        solved += out.status == "mpc"
    assert solved >= 10, "most scenes with active rows must be solved by the NLP"


def test_first_action_keeps_the_one_step_rows(shields: tuple[Shield, PredictiveShield]) -> None:
    """Option off (per-step decay): the first action keeps the one-step rows."""
    one, mpc = shields
    rng = np.random.default_rng(5)
    solved = 0
    for _ in range(30):
        scene, proposal, risk = random_scene(rng, CFG, n_max=6)
        out = mpc.filter(scene, accel_mps2=proposal, risk=risk)
        ref = one.filter(scene, accel_mps2=proposal, risk=risk)
        a = out.accel_mps2
        _assert_admissible(scene, a)
        if out.rows is not None and out.rows.size:
            assert out.rows.violation(a).max() <= CFG.check_tol_mps2
        # Without speed-up the one-step answer is the greatest point of the same rows, so
        # the predictive shield's first action can never exceed it.
        assert np.all(a <= ref.accel_mps2 + 1e-7)
        solved += out.status == "mpc"
    assert solved >= 10, "most scenes with active rows must be solved by the NLP"


def test_recovery_scene_starts_unsafe(shields: tuple[Shield, PredictiveShield]) -> None:
    _, mpc = shields
    scene = Scene([20.0, 25.0, 0.0], [False, True, True], [(1, 0), (2, -1)], [3.0, 1.0])
    out = mpc.filter(scene, accel_mps2=np.array([0.0, 2.0, 1.0]), risk=np.array([0.0, 0.5, 1.0]))
    assert out.recovering[1] and out.recovering[2]
    assert out.rows is not None and out.rows.violation(out.accel_mps2).max() <= 1e-7
    assert out.accel_mps2[1] < 0.0 and out.accel_mps2[2] == 0.0


def test_nlp_failure_falls_back_to_the_one_step_answer() -> None:
    one, mpc = Shield(CFG), PredictiveShield(CFG, MPCConfig(horizon_steps=4, max_iter=1))
    assert mpc.mpc.invariant_horizon
    rng = np.random.default_rng(0)
    world = PlatoonWorld(PlatoonConfig(followers=3, initial_gap_m=12.0), rng, 8.0, 2.5)
    scene = world.scene()
    risk = proxy_risk(scene)
    out = mpc.filter(scene, accel_mps2=world.careless_proposal(), risk=risk)
    ref = one.filter(scene, accel_mps2=world.careless_proposal(), risk=risk)
    assert out.status == "mpc_fallback" and mpc.nlp_failures == 1
    np.testing.assert_array_equal(out.accel_mps2, ref.accel_mps2)


def _closed_loop(shield: Shield | PredictiveShield, seed: int, steps: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    config = PlatoonConfig(followers=4, initial_gap_m=15.0 + 5.0 * seed, brake_probability=0.03)
    world = PlatoonWorld(config, rng, shield.config.leader_brake, shield.config.accel_max_mps2)
    min_gap, change, speed, fallbacks = np.inf, 0.0, 0.0, 0
    for _ in range(steps):
        scene = world.scene()
        out = shield.filter(scene, accel_mps2=world.careless_proposal(), risk=proxy_risk(scene))
        accel = out.accel_mps2.copy()
        accel[0] = world.leader_accel()
        world.step(accel, shield.config.dt_s)
        min_gap = min(min_gap, float(world.gaps_m().min()))
        change += float(np.abs(out.accel_mps2 - out.proposal_mps2)[1:].mean())
        speed += float(world.speed_mps[1:].mean())
        fallbacks += int(out.fallback.sum())
    return {
        "min_gap": min_gap,
        "change": change / steps,
        "speed": speed / steps,
        "fallbacks": float(fallbacks),
    }


@pytest.mark.parametrize("seed", range(2))
def test_closed_loop_platoon_is_safe(seed: int) -> None:
    """Default (invariant horizon): no collision, no fallback, every first action accepted."""
    mpc = PredictiveShield(CFG)
    got = _closed_loop(mpc, seed, steps=250)
    ref = _closed_loop(Shield(CFG), seed, steps=250)
    assert got["min_gap"] > 0.0 and ref["min_gap"] > 0.0
    assert got["fallbacks"] == 0.0
    assert mpc.row_rejections == 0 and mpc.nlp_failures == 0
    assert abs(got["speed"] - ref["speed"]) < 0.05 * ref["speed"] + 0.1


@pytest.mark.parametrize("seed", range(2))
def test_closed_loop_platoon_decay_option_is_close_to_one_step(seed: int) -> None:
    mpc = PredictiveShield(CFG, MPCConfig(invariant_horizon=False))
    got = _closed_loop(mpc, seed, steps=250)
    ref = _closed_loop(Shield(CFG), seed, steps=250)
    assert got["min_gap"] > 0.0 and ref["min_gap"] > 0.0
    assert got["fallbacks"] == 0.0
    assert mpc.row_rejections == 0
    # Same leader (same seed): the predictive shield is never far from the one-step one.
    assert abs(got["speed"] - ref["speed"]) < 0.05 * ref["speed"] + 0.1
    assert got["change"] >= ref["change"] - 0.05 * ref["change"]


def test_importing_the_module_does_not_import_casadi() -> None:
    code = "import sys, rarl_safe.shield.mpc; print('casadi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_shield_mode_mpc_delegates_to_the_predictive_shield() -> None:
    from rarl_safe.shield import Scene, Shield

    scene = Scene([20.0, 20.0], [False, True], [[1, 0]], [25.0])
    shield = Shield(mode="mpc")
    out = shield.filter(scene, accel_mps2=[0.0, 2.5], risk=[0.0, 0.3])
    assert out.status in ("mpc", "mpc_fallback", "unchanged")
    assert np.isfinite(out.accel_mps2).all() and out.accel_mps2[1] < 2.5
    with pytest.raises(ValueError, match="mode"):
        Shield(mode="predictive")

"""Delay and noise in the state box: the delay lemmas are PROVED for the default sensing
bounds, REFUTED for a shield that ignores them (the counterexample replays through the real
Shield), and the z3 model of the compensator is the compensator's own numbers."""

from __future__ import annotations

import numpy as np
import pytest
import z3

from rarl_safe.shield import Scene, ShieldConfig
from rarl_safe.shield.config import SensingBounds
from rarl_safe.shield.delay import DelayCompensator, SensedScene
from rarl_safe.verify.engine import PROVED, REFUTED
from rarl_safe.verify.lemmas_delay import delay_lemmas
from rarl_safe.verify.replay_delay import replay_delay
from rarl_safe.verify.run import VerifyReport, verify_config
from rarl_safe.verify.symbolic import SymbolicShield, value
from tests.verify.conftest import TEST_TIMEOUT_S

DELAY_LEMMAS = {
    "delay_leader_reachable",
    "delay_ego_monotone",
    "delay_reading_bound",
    "delay_virtual_below_true",
    "delay_invariance",
    "delay_no_collision_within_step",
}


def test_default_sensing_bounds_are_proved(default_report: VerifyReport) -> None:
    got = {r.name: r.result for r in default_report.lemmas if r.name in DELAY_LEMMAS}
    assert got == dict.fromkeys(DELAY_LEMMAS, PROVED)
    assert default_report.box["gap_error_m"] == [-0.4, 0.4]
    assert default_report.box["reading_age_s"][1] == pytest.approx(0.3)


def test_larger_bounds_are_proved_too() -> None:
    cfg = ShieldConfig(sensing=SensingBounds(max_delay_s=0.2, human_max_delay_s=0.5,
                                             gap_error_m=1.0, speed_error_mps=0.5))
    report = verify_config(cfg, TEST_TIMEOUT_S, only=("delay_invariance",))
    assert {r.name: r.result for r in report.lemmas}["delay_invariance"] == PROVED


def test_shield_ignoring_the_bounds_is_refuted_and_replays() -> None:
    cfg = ShieldConfig(sensing=SensingBounds(compensate=False))
    report = verify_config(cfg, TEST_TIMEOUT_S, only=("delay_invariance",))
    res = {r.name: r for r in report.lemmas}["delay_invariance"]
    assert res.result == REFUTED
    assert res.counterexample is not None
    out = replay_delay(res.counterexample, cfg)
    assert out["violation"] is not None, out
    assert out["next_barrier_m"] < 0.0 <= out["barrier_m"]
    # The compensating shield on the same readings keeps the real barrier >= 0.
    assert replay_delay(res.counterexample, ShieldConfig())["next_barrier_m"] >= 0.0


@pytest.mark.parametrize("seed", range(5))
def test_z3_model_is_the_compensator(seed: int) -> None:
    """The direct statement's virtual gap and speeds equal DelayCompensator's at random
    points (one step of age: the previous command in the history)."""
    cfg = ShieldConfig()
    lemma = {lem.name: lem for lem in delay_lemmas(SymbolicShield(cfg))}["delay_invariance"]
    ob = lemma.direct
    rng = np.random.default_rng(seed)
    point = {
        "reading_gap_m": rng.uniform(0, 60), "reading_follower_speed_mps": rng.uniform(0, 35),
        "reading_leader_speed_mps": rng.uniform(0, 35),
        "previous_follower_accel_mps2": rng.uniform(-6, 2.5),
        "previous_leader_accel_mps2": rng.uniform(-8, 3),
        "follower_accel_mps2": 0.0, "leader_accel_mps2": 0.0,
        "gap_error_m": rng.uniform(-0.4, 0.4), "follower_speed_error_mps": rng.uniform(-0.1, 0.1),
        "leader_speed_error_mps": rng.uniform(-0.1, 0.1), "risk_weight": 0.5,
    }
    subs = {ob.variables[k]: x for k, x in point.items()}
    readings = (point["reading_gap_m"] + point["gap_error_m"],
                point["reading_follower_speed_mps"] + point["follower_speed_error_mps"],
                point["reading_leader_speed_mps"] + point["leader_speed_error_mps"])
    comp, ids = DelayCompensator(cfg), ("ego", "leader")

    def sensed(age: int) -> SensedScene:
        scene = Scene([readings[1], readings[2]], [True, False], [[0, 1]], [readings[0]], ids)
        return SensedScene(scene, np.array([age, age]), np.array([age]), np.array([readings[2]]))

    comp.virtual_scene(sensed(0))
    comp.record(ids, np.array([True, False]), np.array([point["previous_follower_accel_mps2"],
                                                        0.0]))
    out = comp.virtual_scene(sensed(1))
    gap_z3 = value(ob.derived["virtual_gap_m"], subs)
    assert out.scene.gap_m[0] == pytest.approx(max(gap_z3, 0.0), abs=1e-9)
    assert out.forced[0] == (gap_z3 < 0.0)
    assert out.speed_upper_mps[0] == pytest.approx(
        value(ob.derived["virtual_follower_speed_mps"], subs), abs=1e-9)
    assert out.scene.speed_mps[2] == pytest.approx(
        value(ob.derived["virtual_leader_speed_mps"], subs), abs=1e-9)


def test_reachability_lemma_can_fail() -> None:
    """The reachability statement is not vacuous: a leader braking harder than B_L breaks it."""
    S = SymbolicShield(ShieldConfig())
    lemma = {lem.name: lem for lem in delay_lemmas(S)}["delay_leader_reachable"]
    ob = lemma.direct
    a = ob.variables["delay_accel_mps2"]
    solver = z3.Solver()
    premises = [p for p in ob.premises if not z3.eq(p, a >= -S.bl)]
    solver.add(*premises, a >= -2 * S.bl, z3.Not(ob.goal))
    assert solver.check() == z3.sat

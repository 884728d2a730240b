"""Lane-change admission against the target lane's obstacles and route continuation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rarl_safe.shield import LaneChangeReason, LateralRelations, Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import barrier_m, required_gap_m
from rarl_safe.shield.lane_change import _ego_profile
from tests.shield.test_properties import _condition_margin

CFG = ShieldConfig()
LEFT, RIGHT = 1, -1
INF = float("inf")


def _solo(
    obstacle: tuple[float, float] = (INF, INF), continues: tuple[bool, bool] = (True, True)
) -> Scene:
    lateral = LateralRelations(
        np.zeros((0, 2)), [], [], [], [[True, True]], obstacle_m=[obstacle], continues=[continues]
    )
    return Scene([20.0], [True], np.zeros((0, 2)), [], lateral=lateral)


def test_lane_that_does_not_lead_on_is_refused() -> None:
    out = Shield(CFG).filter(
        _solo(continues=(False, True)), accel_mps2=[0.0], risk=[0.0], lane_change=[RIGHT]
    )
    assert out.lane_change[0] == 0 and out.lane_change_reason[0] == LaneChangeReason.ROUTE
    assert "refused [route]" in " ".join(out.explain())
    ok = Shield(CFG).filter(
        _solo(continues=(False, True)), accel_mps2=[0.0], risk=[0.0], lane_change=[LEFT]
    )
    assert ok.lane_change[0] == LEFT


def test_close_target_lane_obstacle_refuses_with_its_margin() -> None:
    # A red light 40 m ahead on the left lane at 20 m/s: no stopping within the barrier.
    out = Shield(CFG).filter(
        _solo(obstacle=(INF, 40.0)), accel_mps2=[0.0], risk=[0.3], lane_change=[LEFT]
    )
    assert out.lane_change[0] == 0 and out.lane_change_reason[0] == LaneChangeReason.OBSTACLE
    assert out.lanes is not None and out.lanes.barrier_m[0] < 0.0
    assert out.lanes.neighbour[0] == -1


def test_far_obstacle_is_admitted_and_becomes_a_relation() -> None:
    _, v, x = _ego_profile(20.0, 0.0, CFG)
    need = float(np.max(x + required_gap_m(v, 0.0, 0.3, CFG)))
    for gap, admitted in ((need + 0.5, True), (need - 0.5, False)):
        out = Shield(CFG).filter(
            _solo(obstacle=(INF, gap)), accel_mps2=[0.0], risk=[0.3], lane_change=[LEFT]
        )
        assert (out.lane_change[0] == LEFT) == admitted
    assert out.scene.n_pairs == 0  # the refused one added nothing
    ok = Shield(CFG).filter(
        _solo(obstacle=(INF, need + 0.5)), accel_mps2=[2.0], risk=[0.3], lane_change=[0]
    )
    assert ok.scene.n_pairs == 0  # no change proposed: the target lane's obstacle is not added
    ok = Shield(CFG).filter(
        _solo(obstacle=(INF, need + 0.5)), accel_mps2=[0.0], risk=[0.3], lane_change=[LEFT]
    )
    assert ok.scene.pairs.tolist() == [[0, -1]] and ok.scene.gap_m[0] == pytest.approx(need + 0.5)
    assert not ok.scene.comfort.any()


def test_new_fields_are_optional_and_validated() -> None:
    lat = LateralRelations(np.zeros((0, 2)), [], [], [], [[True, False]])
    assert lat.continues.tolist() == [[True, True]] and np.isinf(lat.obstacle_m).all()
    with pytest.raises(ValueError, match=r"obstacle_m\[0, 1\]"):
        LateralRelations(np.zeros((0, 2)), [], [], [], [[True, True]], obstacle_m=[[1.0, -1.0]])
    with pytest.raises(ValueError, match="continues must have shape"):
        LateralRelations(np.zeros((0, 2)), [], [], [], [[True, True]], continues=[True])


@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=150, deadline=None)
def test_admitted_changes_keep_the_target_lane_obstacle(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 6))
    speed = rng.uniform(0.0, 35.0, n)
    obstacle = np.where(rng.random((n, 2)) < 0.6, rng.uniform(0.0, 200.0, (n, 2)), np.inf)
    continues = rng.random((n, 2)) < 0.8
    lateral = LateralRelations(
        np.zeros((0, 2)), [], [], [], rng.random((n, 2)) < 0.9, obstacle, continues
    )
    scene = Scene(speed, np.ones(n, bool), np.zeros((0, 2)), [], lateral=lateral)
    proposal = rng.integers(-1, 2, n)
    accel = rng.uniform(-6.0, 2.5, n)
    risk = rng.uniform(0.0, 1.0, n)
    out = Shield(CFG).filter(scene, accel_mps2=accel, risk=risk, lane_change=proposal)
    for i in np.flatnonzero(out.lane_change):
        col = 1 if out.lane_change[i] > 0 else 0
        assert continues[i, col]
        if np.isfinite(obstacle[i, col]):  # kept over the manoeuvre, and added as a relation
            _, v, x = _ego_profile(float(speed[i]), float(out.clipped_mps2[i]), CFG)
            assert np.all(barrier_m(obstacle[i, col] - x, v, 0.0, risk[i], CFG) >= 0.0)
            assert [i, -1] in out.scene.pairs.tolist()
    refused = (proposal != 0) & (out.lane_change == 0)
    cols = np.where(proposal > 0, 1, 0)
    no_route = refused & lateral.allowed[np.arange(n), cols] & ~continues[np.arange(n), cols]
    assert np.all(out.lane_change_reason[no_route] == LaneChangeReason.ROUTE)
    assert np.all(_condition_margin(out.scene, out, risk, CFG) >= -1e-6)

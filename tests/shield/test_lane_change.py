"""Lane changes: admission against the target lane, refusal reasons, joint resolution."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rarl_safe.shield import LaneChangeReason, LateralRelations, Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import barrier_m, required_gap_m
from tests.shield.test_properties import _condition_margin

CFG = ShieldConfig()
LEFT, RIGHT, AHEAD, BEHIND = 1, -1, 1, -1


def _scene(
    lat_rows: list[tuple[int, int, int, int, float]],
    speeds: list[float],
    controlled: list[bool],
    allowed: list[tuple[bool, bool]] | None = None,
) -> Scene:
    n = len(speeds)
    rows = np.array([r[:2] for r in lat_rows], dtype=np.int64).reshape(-1, 2)
    lateral = LateralRelations(
        pairs=rows,
        side=[r[2] for r in lat_rows],
        role=[r[3] for r in lat_rows],
        gap_m=[r[4] for r in lat_rows],
        allowed=allowed if allowed is not None else [(True, True)] * n,
    )
    return Scene(speeds, controlled, np.zeros((0, 2), np.int64), [], lateral=lateral)


def test_without_lane_change_nothing_changes() -> None:
    scene = _scene([], [20.0], [True])
    out = Shield(CFG).filter(scene, accel_mps2=[1.0], risk=[0.2])
    assert out.lane_change.tolist() == [0] and out.lane_change_reason.tolist() == [0]


def test_empty_target_lane_is_admitted_only_where_the_road_allows() -> None:
    scene = _scene([], [20.0, 20.0], [True, True], allowed=[(False, True), (False, True)])
    out = Shield(CFG).filter(
        scene, accel_mps2=[0.0, 0.0], risk=[0.2, 0.2], lane_change=[LEFT, RIGHT]
    )
    assert out.lane_change.tolist() == [LEFT, 0]
    assert out.lane_change_reason[1] == LaneChangeReason.ROAD
    assert "refused [road]" in " ".join(out.explain())


def test_close_target_leader_refuses_with_its_margin() -> None:
    need = float(required_gap_m(25.0, 20.0, 0.5, CFG))
    near = _scene([(0, 1, LEFT, AHEAD, need - 1.0)], [25.0, 20.0], [True, False])
    far = _scene([(0, 1, LEFT, AHEAD, need + 40.0)], [25.0, 20.0], [True, False])
    shield = Shield(CFG)
    refused = shield.filter(near, accel_mps2=[0.0, 0.0], risk=[0.5, 0.0], lane_change=[1, 0])
    assert refused.lane_change[0] == 0
    assert refused.lane_change_reason[0] == LaneChangeReason.LEADER
    assert refused.lanes is not None and refused.lanes.barrier_m[0] < 0.0
    assert refused.lanes.neighbour[0] == 1
    ok = shield.filter(far, accel_mps2=[0.0, 0.0], risk=[0.5, 0.0], lane_change=[1, 0])
    assert ok.lane_change[0] == LEFT
    # The new leader is now a relation the acceleration keeps safe.
    assert ok.scene.n_pairs == 1 and tuple(ok.scene.pairs[0]) == (0, 1)


def test_fast_human_follower_behind_refuses() -> None:
    # A human 30 m behind at 35 m/s while the ego does 20 m/s: it would have to brake hard.
    scene = _scene([(0, 1, RIGHT, BEHIND, 30.0)], [20.0, 35.0], [True, False])
    out = Shield(CFG).filter(scene, accel_mps2=[0.0, 0.0], risk=[0.0, 0.0], lane_change=[-1, 0])
    assert out.lane_change[0] == 0 and out.lane_change_reason[0] == LaneChangeReason.FOLLOWER


def test_higher_risk_refuses_a_gap_that_low_risk_admits() -> None:
    scene = _scene([(0, 1, LEFT, BEHIND, 28.0)], [25.0, 25.0], [True, False])
    shield = Shield(CFG)
    low = shield.filter(scene, accel_mps2=[0.0, 0.0], risk=[0.0, 0.0], lane_change=[1, 0])
    high = shield.filter(scene, accel_mps2=[0.0, 0.0], risk=[1.0, 0.0], lane_change=[1, 0])
    assert low.lane_change[0] == LEFT and high.lane_change[0] == 0


def test_two_vehicles_into_one_gap_second_is_refused() -> None:
    # Vehicles 0 (right lane, going left) and 2 (left lane, going right) both aim at the
    # gap between leader 1 and follower 3 in the middle lane.
    rows = [
        (0, 1, LEFT, AHEAD, 80.0),
        (0, 3, LEFT, BEHIND, 80.0),
        (2, 1, RIGHT, AHEAD, 80.0),
        (2, 3, RIGHT, BEHIND, 80.0),
    ]
    scene = _scene(rows, [20.0, 20.0, 20.0, 20.0], [True, False, True, False])
    out = Shield(CFG).filter(
        scene, accel_mps2=np.zeros(4), risk=np.zeros(4), lane_change=[LEFT, 0, RIGHT, 0]
    )
    assert out.lane_change.tolist() == [LEFT, 0, 0, 0]
    assert out.lane_change_reason[2] == LaneChangeReason.CONFLICT


def test_controlled_follower_is_coupled_to_the_new_leader() -> None:
    # Ego 0 changes in front of controlled vehicle 1, which proposes full throttle.
    scene = _scene([(0, 1, LEFT, BEHIND, 30.0)], [25.0, 25.0], [True, True])
    out = Shield(CFG).filter(scene, accel_mps2=[0.0, 2.5], risk=[0.0, 0.0], lane_change=[1, 0])
    assert out.lane_change[0] == LEFT
    assert (1, 0) in {tuple(p) for p in out.scene.pairs}
    assert out.accel_mps2[1] < 2.5  # the follower now keeps its barrier to the ego
    assert np.all(_condition_margin(out.scene, out, np.zeros(2), CFG) >= -1e-6)


@pytest.mark.parametrize("bad", [[2, 0], [0.5, 0]])
def test_bad_lane_change_values(bad: list[float]) -> None:
    scene = _scene([], [20.0, 20.0], [True, True])
    with pytest.raises(ValueError, match=r"lane_change\[0\]"):
        Shield(CFG).filter(scene, accel_mps2=[0.0, 0.0], risk=[0.0, 0.0], lane_change=bad)


def _random_lateral_scene(rng: np.random.Generator) -> tuple[Scene, np.ndarray, np.ndarray]:
    n = int(rng.integers(2, 9))
    speed = rng.uniform(0.0, 35.0, n)
    controlled = rng.random(n) < 0.6
    rows = []
    for ego in range(n):
        for side in (LEFT, RIGHT):
            for role in (AHEAD, BEHIND):
                if rng.random() < 0.5:
                    other = int(rng.integers(0, n - 1))
                    other += other >= ego
                    rows.append((ego, other, side, role, float(rng.uniform(0.0, 120.0))))
    lateral = LateralRelations(
        pairs=np.array([r[:2] for r in rows], dtype=np.int64).reshape(-1, 2),
        side=[r[2] for r in rows],
        role=[r[3] for r in rows],
        gap_m=[r[4] for r in rows],
        allowed=rng.random((n, 2)) < 0.8,
    )
    scene = Scene(speed, controlled, np.zeros((0, 2), np.int64), [], lateral=lateral)
    return scene, rng.integers(-1, 2, n), rng.uniform(0.0, 1.0, n)


@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=150, deadline=None)
def test_admitted_changes_keep_every_barrier(seed: int) -> None:
    rng = np.random.default_rng(seed)
    scene, proposal, risk = _random_lateral_scene(rng)
    accel = rng.uniform(-6.0, 2.5, scene.n_vehicles)
    out = Shield(CFG).filter(scene, accel_mps2=accel, risk=risk, lane_change=proposal)
    assert out.lanes is not None
    ctrl = scene.controlled
    # Refused or admitted, every controlled proposal gets a reason; others get none.
    assert np.all((out.lane_change_reason > 0) == (ctrl & (proposal != 0)))
    assert np.all(out.lane_change[~ctrl] == 0)
    for k, (follower, leader) in enumerate(out.scene.pairs):
        gap = out.scene.gap_m[k]
        if scene.controlled[follower]:
            h = barrier_m(
                gap, scene.speed_mps[follower], scene.speed_mps[leader], risk[follower], CFG
            )
            assert h >= 0.0, "an admitted change put a controlled follower outside its safe set"
        else:  # a human follower: never forced beyond comfortable braking
            comfort = CFG.risk.comfort_brake(risk[leader])
            need = required_gap_m(
                scene.speed_mps[follower],
                scene.speed_mps[leader],
                risk[leader],
                CFG,
                follower_brake_mps2=comfort,
                leader_brake_mps2=comfort,
            )
            assert gap >= need
    assert np.all(_condition_margin(out.scene, out, risk, CFG) >= -1e-6)

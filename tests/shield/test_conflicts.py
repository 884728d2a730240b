"""Conflict zones and stop lines: yielding, commitment, first come first served."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rarl_safe.shield import FIRST_COME, ConflictRelations, Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import step_exact
from rarl_safe.shield.conflict import yield_obstacles

CFG = ShieldConfig()


def _scene(
    speeds: list[float],
    controlled: list[bool],
    entry: list[list[float]],
    exit_: list[list[float]],
    priority: list[int],
) -> Scene:
    pairs = [[0, 1]] * len(priority)
    return Scene(
        speeds,
        controlled,
        np.zeros((0, 2), np.int64),
        [],
        conflicts=ConflictRelations(pairs, entry, exit_, priority),
    )


def test_vehicle_without_priority_stops_at_the_entry() -> None:
    # AV 0 (no priority) 35 m before the zone at 15 m/s; human 1 (priority) 20 m away.
    scene = _scene([15.0, 15.0], [True, False], [[35.0, 20.0]], [[50.0, 35.0]], [1])
    out = Shield(CFG).filter(scene, accel_mps2=[2.0, 0.0], risk=[0.3, 0.0])
    assert out.conflict_stop is not None and out.conflict_stop.tolist() == [[True, False]]
    assert tuple(out.scene.pairs[-1]) == (0, -1) and out.scene.gap_m[-1] == 35.0
    assert out.accel_mps2[0] < 2.0


def test_vehicle_that_clears_long_before_the_other_arrives_goes() -> None:
    # AV 8 m from a 10 m zone at 15 m/s (clears in ~1.2 s); the human is 300 m away.
    scene = _scene([15.0, 15.0], [True, False], [[8.0, 300.0]], [[23.0, 315.0]], [1])
    out = Shield(CFG).filter(scene, accel_mps2=[1.0, 0.0], risk=[0.0, 0.0])
    assert out.conflict_stop is not None and not out.conflict_stop.any()


def test_committed_vehicle_is_not_asked_to_stop_and_the_other_yields() -> None:
    # AV 0 cannot stop before the entry any more (10 m at 20 m/s); controlled AV 1 has
    # priority but must yield to the committed one that will not clear before it arrives.
    scene = _scene([20.0, 15.0], [True, True], [[10.0, 25.0]], [[30.0, 40.0]], [1])
    stops, _, _ = yield_obstacles(
        scene.conflicts, scene.speed_mps, scene.controlled, np.zeros(2), CFG
    )
    assert stops.tolist() == [[False, True]]


def test_first_come_first_served_between_controlled_vehicles() -> None:
    scene = _scene([15.0, 15.0], [True, True], [[30.0, 50.0]], [[45.0, 65.0]], [FIRST_COME])
    stops, _, _ = yield_obstacles(
        scene.conflicts, scene.speed_mps, scene.controlled, np.zeros(2), CFG
    )
    assert stops.tolist() == [[False, True]]


@given(seed=st.integers(0, 2**32 - 1))
@settings(max_examples=300, deadline=None)
def test_two_controlled_vehicles_never_both_go_within_the_margin(seed: int) -> None:
    rng = np.random.default_rng(seed)
    c = int(rng.integers(1, 6))
    speed = rng.uniform(0.0, 20.0, 2)
    entry = rng.uniform(-5.0, 80.0, (c, 2))
    exit_ = entry + rng.uniform(5.0, 25.0, (c, 2))
    conflicts = ConflictRelations(np.tile([0, 1], (c, 1)), entry, exit_, rng.integers(-1, 2, c))
    risk = rng.uniform(0.0, 1.0, 2)
    stops, _, _ = yield_obstacles(conflicts, speed, np.array([True, True]), risk, CFG)
    v = speed[conflicts.pairs]
    committed = (entry <= 0.0) | (entry < v * v / (2 * CFG.brake_mps2))
    reach = np.where(
        entry <= 0,
        0.0,
        (np.sqrt(v**2 + 2 * CFG.conflict_other_accel_mps2 * np.maximum(entry, 0)) - v)
        / CFG.conflict_other_accel_mps2,
    )
    with np.errstate(divide="ignore"):
        clear = np.maximum(exit_, 0) / np.maximum(v, 1e-9)
    margin = CFG.risk.conflict_margin(risk[conflicts.pairs])
    first = np.stack(
        [clear[:, 0] + margin[:, 0] <= reach[:, 1], clear[:, 1] + margin[:, 1] <= reach[:, 0]], 1
    )
    both_go = ~stops[:, 0] & ~stops[:, 1]
    unsafe = both_go & ~first[:, 0] & ~first[:, 1] & ~(committed[:, 0] & committed[:, 1])
    assert not unsafe.any()
    assert not (stops & committed).any(), "a vehicle that cannot stop is never told to"


def test_red_light_is_never_run_when_stopping_is_possible() -> None:
    """A careless controller at full throttle towards a stop line that it can still stop at."""
    shield = Shield(CFG)
    speed, position, line = np.array([20.0]), 0.0, 80.0
    for _ in range(300):
        scene = Scene(speed, [True], [[0, -1]], [max(line - position, 0.0)])
        out = shield.filter(scene, accel_mps2=[2.5], risk=[0.5])
        speed, dist = step_exact(speed, out.accel_mps2, CFG.dt_s)
        position += float(dist[0])
        assert position < line
    assert speed[0] < 0.05, "the vehicle should have (nearly) come to a stop"
    assert line - position >= float(CFG.risk.standstill_gap(0.5)) - 1e-6

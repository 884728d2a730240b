"""The deadlock detector (scenarios/sumo/deadlock.py) on hand-made scenes, no SUMO."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.deadlock import DeadlockDetector, find_cycles
from scenarios.sumo.scene import Scene


def _scene(t: float, speed: list[float], leaders: list[tuple[int, int, float]],
           yields: list[tuple[int, int]], controlled: list[bool] | None = None) -> Scene:
    n = len(speed)
    pairs = np.array([(f, ld) for f, ld, _ in leaders], dtype=np.int64).reshape(-1, 2)
    conf = np.array(yields, dtype=np.int64).reshape(-1, 2)
    return Scene(time_s=t, ids=[f"v{i}" for i in range(n)], speed_mps=np.array(speed),
                 accel_mps2=np.zeros(n), lane_ids=["e_0"] * n, lane_index=np.zeros(n, int),
                 lane_pos_m=np.zeros(n), length_m=np.full(n, 5.0), xy_m=np.zeros((n, 2)),
                 controlled=np.array(controlled if controlled is not None else [True] * n),
                 pairs=pairs, gap_m=np.array([g for *_, g in leaders], dtype=float),
                 pair_kind=np.full(len(leaders), int(ObstacleKind.VEHICLE), dtype=np.int8),
                 lat_pairs=np.zeros((0, 2), np.int64), lat_side=np.zeros(0, np.int8),
                 lat_role=np.zeros(0, np.int8), lat_gap_m=np.zeros(0), conflicts=conf,
                 conflict_ego_dist_m=np.ones(len(conf)), conflict_foe_dist_m=np.ones(len(conf)),
                 conflict_ego_yields=np.ones(len(conf), dtype=bool))


def test_find_cycles_reports_each_cycle_once_with_its_reasons() -> None:
    edges = [("a", "b", "leader"), ("b", "c", "conflict-zone yield"), ("c", "a", "leader"),
             ("d", "a", "leader"), ("e", "e", "yield gate"), ("f", "g", "leader")]
    cycles = find_cycles(edges)
    as_sets = sorted(sorted(v for v, _, _ in c) for c in cycles)
    assert as_sets == [["a", "b", "c"], ["e"]]
    abc = next(c for c in cycles if len(c) == 3)
    # consecutive edges: each one starts where the previous one ended, and it closes
    assert all(abc[k][1] == abc[(k + 1) % 3][0] for k in range(3))
    assert {r for *_, r in abc} == {"leader", "conflict-zone yield"}
    assert find_cycles([("a", "b", "leader"), ("b", "c", "leader")]) == []


def test_standstill_of_60_s_is_a_deadlock_with_its_wait_for_cycle() -> None:
    # v0 follows v1 closely, v1 yields to v2 at a conflict, v2 yields to v0: a cycle; v3 queues
    det = DeadlockDetector(dt_s=1.0)
    leaders = [(0, 1, 3.0), (3, 0, 2.0)]
    yields = [(1, 2), (2, 0)]
    dumps = []
    for t in range(0, 100):
        speed = [0.0, 0.0, 0.0, 0.05] if t >= 10 else [5.0] * 4
        got = det.observe(_scene(float(t), speed, leaders, yields), None)
        if got is not None:
            dumps.append(got)
    assert len(dumps) == 1 and dumps[0]["time_s"] == pytest.approx(70.0)
    graph = dumps[0]
    assert graph["since_s"] == pytest.approx(10.0) and graph["standing"] == 4
    assert [sorted(e[0] for e in c) for c in graph["cycles"]] == [["v0", "v1", "v2"]]
    assert graph["cycle_reasons"] == {"leader": 1, "conflict-zone yield": 2}
    assert ["v3", "v0", "leader"] in graph["edges"]
    # from t = 10 s (the standstill's start) to the last step observed, 99 s
    assert det.deadlock_s == pytest.approx(89.0)
    assert det.vehicles_stuck_60s == 4
    m = det.metrics()
    assert m["deadlock_s"] == pytest.approx(89.0) and len(m["deadlocks"]) == 1


def test_slow_but_moving_traffic_or_a_short_stop_is_not_a_deadlock() -> None:
    det = DeadlockDetector(dt_s=1.0)
    for t in range(200):
        # stops of 50 s separated by 5 s of movement; one vehicle parked the whole time
        speed = [0.0, 0.0] if t % 55 < 50 else [3.0, 3.0]
        det.observe(_scene(float(t), [*speed, 0.0], [], []), None)
    assert det.deadlock_s == 0.0 and det.dumps == []
    assert det.vehicles_stuck_60s == 1  # the parked one: stuck, but the network moves
    empty = DeadlockDetector(dt_s=1.0)
    for t in range(100):
        empty.observe(_scene(float(t), [], [], []), None)
    assert empty.deadlock_s == 0.0  # an empty network is not standing still


def test_hints_name_refused_lane_changes_for_the_next_step_only() -> None:
    det = DeadlockDetector(dt_s=1.0, window_s=2.0)
    sc = _scene(0.0, [0.0, 0.0], [], [])
    det.observe(sc, None)
    det.hint("v0", "v1", "refused lane change")
    det.hint("v0", "gone", "refused lane change")  # not in the scene: dropped
    det.observe(_scene(1.0, [0.0, 0.0], [], []), None)
    det.hint("v1", "v0", "refused lane change")
    graph = det.observe(_scene(2.0, [0.0, 0.0], [], []), None)
    assert graph is not None and graph["edges"] == [["v1", "v0", "refused lane change"]]

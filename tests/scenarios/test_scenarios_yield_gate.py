"""Yield decisions at a link without priority never take a "go" back too late.

Synthetic crossing, no SUMO: a controlled ego on the minor approach ``A_0`` (13.9 m/s) and a
human foe on the priority approach ``B_0`` that slows down and then speeds up again within
what its vType can do (the roundabout-v0 case of heavy demand, careless controller, seed 0,
t = 86.3 s, where the old constant-speed gap test flipped to "yield" with the obstacle 14.5 m
ahead of an AV that needed 14.9 m to stop). The ego obeys every obstacle it is shown (brakes
to stop at it). Asserted over a range of foe start positions: an obstacle never appears
closer than the ego's stopping distance ``v**2 / (2 EGO_BRAKE_MPS2)``, the two never cover
the point at the same time, and the ego passes first in some runs, second in others. (With
the old constant-speed test and no commitment, a foe starting 85 m from the point made the
obstacle appear 1.9 m ahead of an ego that needed 16.1 m.)
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.junctions import AT_POINT_M, CLEAR_MAX_M, NextLinks, junction_rows
from scenarios.sumo.netinfo import NetInfo
from scenarios.sumo.scene import ObstacleRows
from scenarios.sumo.yield_gate import (
    EGO_BRAKE_MPS2,
    FOE_ACCEL_MPS2,
    YieldGate,
    capped_arrival_s,
    stop_distance_m,
)
from tests.scenarios.crossing import two_path_net

DT = 0.1
LANE_M = 200.0
PATH_M = 40.0
LENGTH = 4.8
V_EGO = 13.9


def _net() -> NetInfo:
    """Approach ``A_0`` -> path ``:A_0`` (+x) and ``B_0`` -> ``:B_0`` (+y), crossing at 20 m."""
    a = np.array([[-20.0, 0.0], [20.0, 0.0]])
    b = np.array([[0.0, -20.0], [0.0, 20.0]])
    return two_path_net(a, b, {"A_0": 13.89, "B_0": 8.33, ":A_0": 13.89, ":B_0": 8.33})


def _sumo() -> SimpleNamespace:
    links = {"ego": [("X_0", False, True, False, ":A_0")], "foe": [("Y_0", True, True, False,
                                                                    ":B_0")]}
    return SimpleNamespace(vehicle=SimpleNamespace(getWidth=lambda vid: 1.8,
                                                   getNextLinks=lambda vid: links[vid]),
                           person=None)


def _foe_accel(t: float, v: float) -> float:
    """Slows at 1 m/s² for 2 s, then speeds up at 2.5 m/s² (below FOE_ACCEL_MPS2) to 10 m/s."""
    if t < 2.0:
        return -1.0
    return 2.5 if v < 10.0 else 0.0


def _encounter(foe_start_m: float) -> tuple[list[tuple[float, float]], bool, bool]:
    """Run one encounter; return (gap, stopping distance) of each obstacle when it appeared,
    whether the ego passed the point first and whether both covered the point at once."""
    net = _net()
    links = NextLinks(_sumo(), net)
    code = {":A_0": net.path_index[":A_0"], ":B_0": net.path_index[":B_0"]}
    s_pt = 20.0
    x = np.array([-120.0, -foe_start_m])  # fronts relative to the point, along each path
    v = np.array([V_EGO, 6.0])
    entered: dict[str, tuple[float, bool]] = {}
    appeared: list[tuple[float, float]] = []
    shown = both = False
    ego_first: bool | None = None
    t = 0.0
    while x[0] < LENGTH + CLEAR_MAX_M and t < 40.0:
        lanes, lane_path, approach, lane_len, pos = [], [], [], [], []
        for k, path in enumerate((":A_0", ":B_0")):
            s = x[k] + s_pt  # front along the path (negative: on the approach)
            inside = s >= 0.0
            lanes.append(path if inside else path[1:])
            lane_path.append(code[path] if inside else -1)
            approach.append(not inside)
            lane_len.append(PATH_M if inside else LANE_M)
            pos.append(s if inside else LANE_M + s)
        rows = ObstacleRows()
        links.new_step()
        junction_rows(net, links, ["ego", "foe"], lanes, np.array(lane_path), np.array(approach),
                      np.array(lane_len), np.array(pos), np.array([True, False]), v.copy(),
                      np.full(2, LENGTH), rows, 80.0, 1.5, entered, t, np.zeros((0, 2), int))
        pairs, gaps, kinds = rows.arrays()
        mine = gaps[(pairs[:, 0] == 0) & (kinds == int(ObstacleKind.CONFLICT))]
        if mine.size:
            g = float(mine.min())
            if not shown:
                appeared.append((g, float(stop_distance_m(np.array(v[0])))))
            a_ego = -min(EGO_BRAKE_MPS2, v[0] ** 2 / (2.0 * max(g, 1e-6))) if v[0] > 0 else 0.0
        else:
            a_ego = min(2.0, (V_EGO - v[0]) / DT)
        shown = bool(mine.size)
        cover = (x > -AT_POINT_M) & (x < LENGTH + AT_POINT_M)  # front near, rear not past
        both |= bool(cover.all())
        if ego_first is None and (x >= 0.0).any():
            ego_first = bool(x[0] >= 0.0)
        a = np.array([a_ego, _foe_accel(t, v[1])])
        v_new = np.maximum(v + a * DT, 0.0)
        x += 0.5 * (v + v_new) * DT
        v, t = v_new, t + DT
    return appeared, bool(ego_first), both


def test_capped_arrival_matches_closed_form() -> None:
    t = capped_arrival_s(np.array([0.0, 10.0, 100.0]), np.array([5.0, 0.0, 5.0]), 2.0,
                         np.array([10.0, 10.0, 10.0]))
    # 100 m: 6.25 s... accelerating 5 -> 10 takes 2.5 s over 18.75 m, then 81.25 m at 10 m/s
    np.testing.assert_allclose(t, [0.0, np.sqrt(10.0), 2.5 + 8.125])
    assert FOE_ACCEL_MPS2 >= 3.2  # the quickest human vType (drivers.HUMAN_RANGES)


def test_obstacle_never_appears_inside_the_stopping_distance() -> None:
    outcomes = []
    for foe_start in np.arange(20.0, 100.0, 2.5):
        appeared, ego_first, both = _encounter(float(foe_start))
        for gap, need in appeared:
            assert gap >= need - 1e-6, (foe_start, gap, need)
        assert not both, foe_start
        outcomes.append(ego_first)
    assert any(outcomes) and not all(outcomes)  # the ego went first in some, yielded in others


@pytest.mark.parametrize("foe_start", [45.0, 55.0, 65.0])
def test_a_go_is_final(foe_start: float) -> None:
    """Once an obstacle is gone past the commit point it does not come back."""
    appeared, _, _ = _encounter(foe_start)
    assert len(appeared) <= 2


def _decide(gate: YieldGate, y: bool, gap: float, speed: float, cover: bool = False,
            late: bool | None = None) -> tuple[bool, bool]:
    gate.new_step()
    one = np.array([True])
    out, show = gate.decide(["ego", "foe"], np.array([0]), np.array([1]), np.array([0]),
                            np.array([1]), one, np.array([y]),
                            np.array([y if late is None else late]), np.array([cover]),
                            np.array([gap]), np.array([speed]), ~one, ~one)
    return bool(out[0]), bool(show[0])


def test_gate_states() -> None:
    v = V_EGO
    need = float(stop_distance_m(np.array(v)))
    # a new yield the ego cannot obey: reported (shield priority to the foe), no obstacle row
    assert _decide(YieldGate(_net()), True, need - 1.0, v) == (True, False)
    # one it can obey: both; and it lasts while the test fails, even where it could not now
    gate = YieldGate(_net())
    assert _decide(gate, True, need + 1.0, v) == (True, True)
    assert _decide(gate, True, need - 1.0, v) == (True, True)
    # a pass past the commit point commits: a later failing test is ignored
    gate = YieldGate(_net())
    assert _decide(gate, False, need, v) == (False, False)
    assert _decide(gate, True, need - 1.0, v) == (False, False)
    # ... unless the foe covers the point
    assert _decide(gate, True, need - 2.0, v, cover=True) == (True, True)
    # a "go" while the gap test fails (another rule's) does not commit
    gate = YieldGate(_net())
    assert _decide(gate, False, need, v, late=True) == (False, False)
    assert _decide(gate, True, need - 1.0, v) == (True, False)
    # a step without a decision forgets the commitment
    gate = YieldGate(_net())
    assert _decide(gate, False, need, v) == (False, False)
    gate.new_step()
    assert _decide(gate, True, need + 1.0, v) == (True, True)

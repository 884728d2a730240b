"""Humans beside a conflicting path are foes too (scenarios/sumo/lane_change_foes.py): the
roundabout case of t = 720.9 s (heavy, ``sumo`` + shield, seed 31337), where a ring car on
the inner lane changed onto the outer one inside the junction, past the entering AV's commit
point. Synthetic junction, no SUMO."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from scenarios.registry import get_spec
from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.junctions import CONFLICT_MARGIN_M, NextLinks, junction_rows
from scenarios.sumo.lane_change_foes import parallel_paths
from scenarios.sumo.netinfo import NetInfo, _densify, first_intersection, load_netinfo
from scenarios.sumo.scene import ObstacleRows


def _net() -> NetInfo:
    """Ring edge ``:R`` with lanes ``:R_0`` (y = 0) and ``:R_1`` (y = 3.5), both +x from
    x = -20 to 20; entry path ``:E_0`` from (0, -3) to (0, 1): it crosses ``:R_0`` only, 3 m
    after its start."""
    r0 = np.array([[-20.0, 0.0], [20.0, 0.0]])
    r1 = np.array([[-20.0, 3.5], [20.0, 3.5]])
    e = np.array([[0.0, -3.0], [0.0, 1.0]])
    info = NetInfo()
    info.path_shape = {":R_0": r0, ":R_1": r1, ":E_0": e}
    info.path_from = {":R_0": "A_0", ":R_1": "A_1", ":E_0": "E_0"}
    info.path_to = {":R_0": "X_0", ":R_1": "X_1", ":E_0": "X_0"}
    hit = first_intersection(e, r0)
    assert hit is not None and first_intersection(e, r1) is None
    info.conflicts = {":E_0": [(":R_0", hit[0], hit[1])], ":R_0": [(":E_0", hit[1], hit[0])],
                      ":R_1": []}
    info.lane_length = {":R_0": 40.0, ":R_1": 40.0, ":E_0": 4.0, "E_0": 100.0, "A_1": 100.0}
    info.lane_speed_mps = {":R_0": 8.33, ":R_1": 8.33, ":E_0": 8.33, "E_0": 13.89,
                           "A_1": 8.33}
    _densify(info)
    return info


def _rows(ego_pos_m: float, ego_speed: float, human_lane: str,
          human_pos_m: float) -> list[float]:
    """Gaps of the ego's CONFLICT rows with the human on ``human_lane`` (inside ``:R_1``
    or on another path) at ``human_pos_m``; the ego on its approach ``E_0``."""
    net = _net()
    links_of = {"ego": [("X_0", False, True, False, ":E_0")]}  # no priority (an entry)
    sumo = SimpleNamespace(vehicle=SimpleNamespace(getWidth=lambda vid: 1.8,
                                                   getNextLinks=lambda vid: links_of[vid]),
                           edge=SimpleNamespace(getLastStepPersonIDs=lambda e: []),
                           person=None, trafficlight=None)
    links = NextLinks(sumo, net)
    links.new_step()
    code = net.path_index[human_lane]
    rows = ObstacleRows()
    junction_rows(net, links, ["ego", "h"], ["E_0", human_lane], np.array([-1, code]),
                  np.array([True, False]), np.array([100.0, 40.0]),
                  np.array([ego_pos_m, human_pos_m]), np.array([True, False]),
                  np.array([ego_speed, 8.0]), np.array([4.8, 4.8]), rows, 60.0, 1.5, {},
                  0.0, np.zeros((0, 2), dtype=np.int64))
    pairs, gaps, kinds = rows.arrays()
    mine = (pairs[:, 0] == 0) & (kinds == int(ObstacleKind.CONFLICT))
    return [float(g) for g in gaps[mine]]


def test_parallel_paths_pair_the_lanes_of_one_junction_edge() -> None:
    net = _net()
    par = parallel_paths(net)
    idx = net.path_index
    assert par[idx[":R_0"]] == [idx[":R_1"]] and par[idx[":R_1"]] == [idx[":R_0"]]
    assert par[idx[":E_0"]] == []
    ring = load_netinfo(get_spec("roundabout-v0").net_file)
    rpar = parallel_paths(ring)
    assert rpar[ring.path_index[":rW_2_1"]] == [ring.path_index[":rW_2_0"]]


def test_a_human_on_the_lane_beside_a_conflicting_path_makes_the_entry_wait() -> None:
    # the human 10 m into the inner lane, 10 m from the point if it changed out; the ego
    # 30 m before its stop line at 8 m/s: it can stop, and it waits CONFLICT_MARGIN_M before
    # the point (3 m into its path)
    gaps = _rows(70.0, 8.0, ":R_1", 10.0)
    assert gaps == [30.0 + 3.0 - CONFLICT_MARGIN_M]
    # a human past the point (its rear clear of it) is no foe
    assert _rows(70.0, 8.0, ":R_1", 36.0) == []
    # the same human on the conflicting lane itself is the ordinary conflict (a row too)
    assert _rows(70.0, 8.0, ":R_0", 10.0)


def test_no_shadow_row_inside_the_stopping_distance() -> None:
    # 3 m before the stop line at 12 m/s the ego cannot stop before the point: no new row
    assert _rows(97.0, 12.0, ":R_1", 10.0) == []

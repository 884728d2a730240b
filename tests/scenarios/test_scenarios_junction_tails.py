"""A vehicle whose front has left the junction still blocks the paths its rear lies across.

Synthetic crossing, no SUMO: a 12 m truck came along ``:B_0`` (the crossing with ``:A_0`` 5 m
before that path's end) and stands on its exit lane ``Y_0``. Regression for roundabout-v0,
heavy, careless controller, seed 0, t = 83.3 s: a truck stopped 6.8 m into ``ring_EN_1`` lay
across the ring path ``:rE_4_0``, and an AV on it drove into the truck's rear with no
conflict reported.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.junctions import CONFLICT_MARGIN_M, NextLinks, junction_rows
from scenarios.sumo.netinfo import NetInfo
from scenarios.sumo.scene import ObstacleRows
from tests.scenarios.crossing import two_path_net

TRUCK_M = 12.0


def _net() -> NetInfo:
    a = np.array([[-20.0, 0.0], [20.0, 0.0]])
    b = np.array([[0.0, -35.0], [0.0, 5.0]])  # the point is 35 m along, 5 m before the end
    return two_path_net(a, b)


def _rows(links: NextLinks, truck_lane: str, truck_pos: float, ego_lane: str,
          ego_pos: float) -> list[tuple[float, int]]:
    """One step: the ego (controlled, 5 m) and the truck; the ego's stationary rows."""
    net = links.net
    lanes = [ego_lane, truck_lane]
    lane_path = np.array([net.path_index.get(ln, -1) for ln in lanes])
    approach = np.array([ln == "A_0" for ln in lanes])
    lane_len = np.array([40.0 if ln.startswith(":") else 100.0 for ln in lanes])
    rows = ObstacleRows()
    links.new_step()
    junction_rows(net, links, ["ego", "truck"], lanes, lane_path, approach, lane_len,
                  np.array([ego_pos, truck_pos]), np.array([True, False]), np.array([5.0, 0.0]),
                  np.array([5.0, TRUCK_M]), rows, 80.0, 1.5, {}, 10.0, np.zeros((0, 2), int))
    pairs, gaps, kinds = rows.arrays()
    return [(float(g), int(k)) for (f, j), g, k in zip(pairs.tolist(), gaps, kinds, strict=True)
            if f == 0 and j == -1]


def _links() -> NextLinks:
    vehicle = SimpleNamespace(getWidth=lambda vid: 1.8,
                              getNextLinks=lambda vid: [("X_0", False, True, False, ":A_0")])
    return NextLinks(SimpleNamespace(vehicle=vehicle, person=None), _net())


@pytest.mark.parametrize(("ego_lane", "ego_pos", "gap"),
                         [(":A_0", 10.0, 20.0 - 10.0 - CONFLICT_MARGIN_M), ("A_0", 90.0, 10.0)])
def test_tail_across_the_path_is_an_obstacle(ego_lane: str, ego_pos: float, gap: float) -> None:
    links = _links()
    _rows(links, ":B_0", 39.0, ego_lane, ego_pos)  # the truck seen on its path
    got = _rows(links, "Y_0", 3.0, ego_lane, ego_pos)  # front 8 m past the point, rear 4 m before
    assert got == [(pytest.approx(gap), int(ObstacleKind.CONFLICT))]
    # inside: 10 m along the path, 4 m before the point; outside: the stop line, 10 m ahead


def test_tail_clear_of_the_point_or_unknown_is_no_obstacle() -> None:
    links = _links()
    _rows(links, ":B_0", 39.0, ":A_0", 10.0)
    assert _rows(links, "Y_0", 15.0, ":A_0", 10.0) == []  # rear 8 m past the point
    assert _rows(_links(), "Y_0", 3.0, ":A_0", 10.0) == []  # never seen on the junction
    links = _links()
    _rows(links, ":B_0", 39.0, ":A_0", 10.0)
    links.forget("truck")
    assert _rows(links, "Y_0", 3.0, ":A_0", 10.0) == []

"""A crossing foe keeps its conflict until its rear is clear of the other path.

Synthetic geometry, no SUMO: two junction paths crossing at a chosen angle. The conflict
(and the ego's yield obstacle) lasts until the foe's rear is past the centreline crossing by
half the sum of widths over the sine of the angle (at least ``AT_POINT_M``, at most
``CLEAR_MAX_M``). Regression for intersection-v0, seed 3, t = 200.1 s: a standing left turner
whose rear had just passed the point was dropped while it still blocked the straight path.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.junctions import (
    AT_POINT_M,
    CLEAR_MAX_M,
    NextLinks,
    conflict_clearance,
    conflict_sines,
    junction_rows,
)
from scenarios.sumo.netinfo import NetInfo
from scenarios.sumo.scene import ObstacleRows
from tests.scenarios.crossing import two_path_net

WIDTH = 1.8
LENGTH = 5.0


def _net(angle_deg: float) -> NetInfo:
    """Path ``:A_0`` along +x through the origin; ``:B_0`` through the origin at the angle."""
    a = np.array([[-20.0, 0.0], [20.0, 0.0]])
    t = np.radians(angle_deg)
    u = np.array([np.cos(t), np.sin(t)])
    b = np.stack([-20.0 * u, 20.0 * u])
    return two_path_net(a, b)


def _sumo() -> SimpleNamespace:
    return SimpleNamespace(vehicle=SimpleNamespace(getWidth=lambda vid: WIDTH), person=None)


def _step(net: NetInfo, foe_front_past_m: float, ego_to_point_m: float = 8.0,
          foe_speed: float = 0.0) -> tuple[tuple[np.ndarray, ...], ObstacleRows]:
    """Ego (controlled) on ``:A_0`` ``ego_to_point_m`` before the point; human foe on ``:B_0``
    with its front ``foe_front_past_m`` past the point; both inside the junction."""
    links = NextLinks(_sumo(), net)
    ia, ib = net.path_index[":A_0"], net.path_index[":B_0"]
    s_a, s_b = float(net.conf_s_ego[ia, ib]), float(net.conf_s_foe[ia, ib])
    pos = np.array([s_a - ego_to_point_m, s_b + foe_front_past_m])
    rows = ObstacleRows()
    out = junction_rows(
        net, links, ["ego", "foe"], [":A_0", ":B_0"], np.array([ia, ib]),
        np.zeros(2, dtype=bool), np.array([40.0, 40.0]), pos,
        np.array([True, False]), np.array([5.0, foe_speed]), np.full(2, LENGTH), rows,
        50.0, 2.0, {"ego": (10.0, True), "foe": (5.0, True)}, 20.0, np.zeros((0, 2), dtype=int),
    )
    return out, rows


def test_clearance_rule() -> None:
    half = np.full(4, WIDTH)
    sines = np.array([1.0, np.sin(np.radians(30.0)), 0.05, 0.0])
    got = conflict_clearance(half, sines)
    np.testing.assert_allclose(got, [AT_POINT_M, 2 * WIDTH, CLEAR_MAX_M, CLEAR_MAX_M])


@pytest.mark.parametrize("angle", [90.0, 50.0, 30.0])
def test_conflict_kept_until_rear_clears_by_width_over_sine(angle: float) -> None:
    net = _net(angle)
    ia, ib = net.path_index[":A_0"], net.path_index[":B_0"]
    sin = conflict_sines(net)[ia, ib]
    assert sin == pytest.approx(np.sin(np.radians(angle)), abs=1e-9)
    clear = float(np.clip(WIDTH / sin, AT_POINT_M, CLEAR_MAX_M))
    # rear just past the point (the recorded case: old rule dropped it): still a conflict,
    # the ego yields and gets a conflict obstacle before the point
    for past_rear in (0.1, clear - 0.1):
        (pairs, de, df, y), rows = _step(net, LENGTH + past_rear)
        assert pairs.tolist() == [[0, 1]] and bool(y[0])
        assert de[0] == pytest.approx(8.0) and df[0] == pytest.approx(-(LENGTH + past_rear))
        _, gaps, kinds = rows.arrays()
        assert list(kinds) == [int(ObstacleKind.CONFLICT)]
        assert gaps[0] == pytest.approx(8.0 - 4.0)
    # rear beyond the clearance: the foe is off the ego's path, no conflict
    (pairs, _, _, _), rows = _step(net, LENGTH + clear + 0.1)
    assert pairs.size == 0 and rows.arrays()[0].size == 0


def test_ego_front_past_the_point_still_drops_the_conflict() -> None:
    """The ego side keeps its front cut-off: once its front is past, it must clear the point
    (yielding there would stop it on the foe's path)."""
    (pairs, _, _, _), _ = _step(_net(90.0), -10.0, ego_to_point_m=-0.5)
    assert pairs.size == 0

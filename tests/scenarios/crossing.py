"""Synthetic junction geometry shared by the junction tests (no SUMO)."""

from __future__ import annotations

import numpy as np

from scenarios.sumo.netinfo import NetInfo, _densify, first_intersection


def two_path_net(a: np.ndarray, b: np.ndarray,
                 lane_speed_mps: dict[str, float] | None = None) -> NetInfo:
    """Approach ``A_0`` -> path ``:A_0`` (polyline ``a``) -> ``X_0`` and ``B_0`` -> ``:B_0``
    (polyline ``b``) -> ``Y_0``, the two paths in conflict where they first cross."""
    hit = first_intersection(a, b)
    assert hit is not None
    info = NetInfo()
    info.path_shape = {":A_0": a, ":B_0": b}
    info.path_from = {":A_0": "A_0", ":B_0": "B_0"}
    info.path_to = {":A_0": "X_0", ":B_0": "Y_0"}
    info.conflicts = {":A_0": [(":B_0", hit[0], hit[1])], ":B_0": [(":A_0", hit[1], hit[0])]}
    if lane_speed_mps is not None:
        info.lane_speed_mps = lane_speed_mps
    _densify(info)
    return info

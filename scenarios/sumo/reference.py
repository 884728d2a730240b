"""A reference controller for the controlled vehicles: vectorised IDM over ``Scene.pairs``
(virtual obstacles included) and a gap-checked lane change off ending lanes.

Not a safety shield: it is the baseline used by the tests and benchmarks to drive the AVs
sensibly, so that the scene's obstacles can be checked end to end.
"""

from __future__ import annotations

import numpy as np

from scenarios.sumo.scene import Scene

IDM_A = 2.0  # max acceleration, m/s²
IDM_B = 3.0  # comfortable deceleration, m/s²
IDM_T = 1.2  # time headway, s
IDM_S0 = 2.5  # standstill gap, m
A_MIN = -8.0  # hardest braking commanded


def idm_accel(scene: Scene, v0: float | np.ndarray = 30.0) -> np.ndarray:
    """IDM acceleration (N,) for every vehicle against its closest leader row (NaN: none)."""
    n = scene.n
    v = scene.speed_mps
    desired = np.broadcast_to(np.asarray(v0, dtype=float), (n,))
    free = IDM_A * (1.0 - (v / np.maximum(desired, 0.1)) ** 4)
    acc = free.copy()
    if scene.pairs.size:
        fol, lead = scene.pairs[:, 0], scene.pairs[:, 1]
        v_lead = np.where(lead >= 0, v[np.maximum(lead, 0)], 0.0)
        dv = v[fol] - v_lead
        brake = v[fol] * dv / (2 * np.sqrt(IDM_A * IDM_B))
        s_star = IDM_S0 + np.maximum(0.0, v[fol] * IDM_T + brake)
        inter = -IDM_A * (s_star / np.maximum(scene.gap_m, 0.1)) ** 2
        per_row = free[fol] + inter
        np.minimum.at(acc, fol, per_row)
    return np.clip(acc, A_MIN, IDM_A)


def merge_lane_change(scene: Scene, ending_lanes: tuple[str, ...], min_gap_m: float = 8.0,
                      ) -> np.ndarray:
    """+1 (change left) for controlled vehicles on an ending lane whose left gaps are free."""
    lc = np.zeros(scene.n, dtype=np.int64)
    on = np.array([ln in ending_lanes for ln in scene.lane_ids], dtype=bool) & scene.controlled
    if not on.any():
        return lc
    blocked = np.zeros(scene.n, dtype=bool)
    if scene.lat_pairs.size:
        left = scene.lat_side == 1
        ego = scene.lat_pairs[:, 0]
        other = scene.lat_pairs[:, 1]
        dv = np.where(scene.lat_role == -1, scene.speed_mps[other] - scene.speed_mps[ego],
                      scene.speed_mps[ego] - scene.speed_mps[other])
        need = min_gap_m + np.maximum(dv, 0.0) * 1.5
        bad = left & (scene.lat_gap_m < need)
        blocked[ego[bad]] = True
    lc[on & ~blocked] = 1
    return lc

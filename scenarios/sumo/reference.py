"""A reference controller for the controlled vehicles: vectorised IDM over ``Scene.pairs``
(virtual obstacles included), a gap-checked lane change off ending lanes and, on request, a
MOBIL lane-change decision (:func:`mobil_lane_change`).

Not a safety shield: it is the baseline used by the tests and benchmarks to drive the AVs
sensibly, so that the scene's obstacles can be checked end to end.
"""

from __future__ import annotations

import numpy as np

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.lanes import scene_lanes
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


# MOBIL (Kesting, Treiber & Helbing 2007) lane-change decision for the controlled vehicles.
MOBIL_POLITENESS = 0.3  # weight of the followers' acceleration change in the incentive
MOBIL_A_THRESHOLD = 0.2  # m/s², incentive needed to change lane (against dithering)
MOBIL_B_SAFE = 4.0  # m/s², the new follower's IDM deceleration must stay above -B_SAFE
MOBIL_MIN_GAP_M = 2.0  # a neighbour closer than this (or alongside) on the target lane blocks
MOBIL_P_CHANGE = 0.5  # with an rng: chance per step that a vehicle acts on a positive decision
_SHARED_KINDS = (ObstacleKind.RED_LIGHT, ObstacleKind.YELLOW_LIGHT, ObstacleKind.PEDESTRIAN,
                 ObstacleKind.CONFLICT, ObstacleKind.EXIT_BLOCKED)


def _idm_pair(v: float, v_lead: float | None, gap: float, v0: float) -> float:
    """Scalar IDM acceleration of a vehicle at speed ``v`` behind a leader (None: free road)."""
    acc = IDM_A * (1.0 - (v / max(v0, 0.1)) ** 4)
    if v_lead is not None:
        s_star = IDM_S0 + max(0.0, v * IDM_T + v * (v - v_lead) / (2 * np.sqrt(IDM_A * IDM_B)))
        acc -= IDM_A * (s_star / max(gap, 0.1)) ** 2
    return float(np.clip(acc, A_MIN, IDM_A))


def mobil_lane_change(scene: Scene, v0: float | np.ndarray = 30.0,
                      rng: np.random.Generator | None = None,
                      politeness: float = MOBIL_POLITENESS,
                      a_threshold: float = MOBIL_A_THRESHOLD,
                      b_safe: float = MOBIL_B_SAFE) -> np.ndarray:
    """MOBIL lane-change commands (N,) in {-1, 0, +1} (right, keep, left) for the controlled
    vehicles; 0 for the others.

    For each side where the edge has a lane (lane index and lane count from the scene's lane
    table; vehicles on junction-internal lanes keep their lane), the new leader and follower
    are the closest rows of ``Scene.lat_pairs`` on that side. The ego's IDM acceleration on the
    target lane is taken against the new leader and against the virtual obstacles that hold on
    every lane (lights, pedestrians, junction conflicts, blocked exits; not a lane end); on
    the current lane it is :func:`idm_accel`. Safety: no neighbour alongside or closer than
    ``MOBIL_MIN_GAP_M``, and the new follower's IDM acceleration behind the ego must stay
    above ``-b_safe``. Incentive: ``a_ego_new - a_ego_old + politeness * (Δa_new_follower +
    Δa_old_follower) > a_threshold``; the side with the larger incentive wins. With ``rng``
    each vehicle acts on a positive decision with probability ``MOBIL_P_CHANGE`` per step
    (a seeded spread of the changes over time); without it the decision is deterministic.
    """
    n = scene.n
    out = np.zeros(n, dtype=np.int64)
    ctrl = scene.controlled_idx
    if ctrl.size == 0:
        return out
    lanes = scene_lanes(scene)
    if lanes is None:
        return out
    tab, codes = lanes
    n_lanes, internal = tab.n_lanes[codes], tab.internal[codes]
    v = scene.speed_mps
    desired = np.broadcast_to(np.asarray(v0, dtype=float), (n,))
    acc = idm_accel(scene, v0)
    # closest neighbour per (ego, side, role); -1 none; alongside / too close marks blocked
    near: dict[tuple[int, int, int], tuple[int, float]] = {}
    blocked: set[tuple[int, int]] = set()
    lat_over = scene.lat_overlap if scene.lat_overlap.size else np.zeros(len(scene.lat_gap_m),
                                                                         dtype=bool)
    for (i, j), s, r, g, o in zip(scene.lat_pairs.tolist(), scene.lat_side.tolist(),
                                  scene.lat_role.tolist(), scene.lat_gap_m.tolist(),
                                  lat_over.tolist(), strict=True):
        if o or g < MOBIL_MIN_GAP_M:
            blocked.add((i, s))
        key = (i, s, r)
        if key not in near or g < near[key][1]:
            near[key] = (j, g)
    # current leader gap of each vehicle (vehicle rows) and the ego's current follower
    lead_of: dict[int, tuple[int, float]] = {}
    shared_gap = np.full(n, np.inf)
    follower_of: dict[int, tuple[int, float]] = {}
    kinds = scene.pair_kind.tolist()
    for (f, ld), g, k in zip(scene.pairs.tolist(), scene.gap_m.tolist(), kinds, strict=True):
        if ld >= 0:
            if f not in lead_of or g < lead_of[f][1]:
                lead_of[f] = (ld, g)
            if ld not in follower_of or g < follower_of[ld][1]:
                follower_of[ld] = (f, g)
        elif k in _SHARED_KINDS:
            shared_gap[f] = min(shared_gap[f], g)
    for i in ctrl.tolist():
        if internal[i]:
            continue
        vi, v0i = float(v[i]), float(desired[i])
        ego_old = float(acc[i])
        old_term = 0.0
        if i in follower_of:  # old follower: behind the ego now, behind the ego's leader after
            f, gf = follower_of[i]
            ld = lead_of.get(i)
            after = (_idm_pair(float(v[f]), float(v[ld[0]]), gf + float(scene.length_m[i])
                               + ld[1], float(desired[f])) if ld is not None
                     else _idm_pair(float(v[f]), None, 0.0, float(desired[f])))
            old_term = after - float(acc[f])
        best, best_gain = 0, a_threshold
        for side in (1, -1):
            has_lane = (scene.lane_index[i] + 1 < n_lanes[i]) if side == 1 else (
                scene.lane_index[i] > 0)
            if not has_lane or (i, side) in blocked:
                continue
            nl = near.get((i, side, 1))
            ego_new = _idm_pair(vi, float(v[nl[0]]) if nl else None, nl[1] if nl else 0.0, v0i)
            if np.isfinite(shared_gap[i]):
                ego_new = min(ego_new, _idm_pair(vi, 0.0, float(shared_gap[i]), v0i))
            new_term = 0.0
            nf = near.get((i, side, -1))
            if nf is not None:
                j, gj = nf
                new_f = _idm_pair(float(v[j]), vi, gj, float(desired[j]))
                if new_f < -b_safe:
                    continue  # safety criterion
                new_term = new_f - float(acc[j])
            gain = ego_new - ego_old + politeness * (new_term + old_term)
            if gain > best_gain:
                best, best_gain = side, gain
        if best and (rng is None or rng.random() < MOBIL_P_CHANGE):
            out[i] = best
    return out

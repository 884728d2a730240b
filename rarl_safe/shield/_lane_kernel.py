"""Compiled (numba) body of :func:`rarl_safe.shield.lane_change.admit_lane_changes`.

The numpy version looped over the proposing vehicles in Python with a dozen small numpy
calls each (the nearest neighbours, the manoeuvre's speed profile, three barriers): about
100 us per proposal. This kernel runs the same decisions, in the same order, with the same
floating-point operations per element (numpy's ``clip``, ``minimum`` and ``min`` written out
as numpy evaluates them, the profile's ``cumsum`` as its sequential sum), so the decisions,
margins and added relations are the same bit for bit (``tests/shield/reference_lanes.py``
keeps the numpy version, ``tests/shield/test_lane_kernel.py`` compares them).

Reason codes are :class:`rarl_safe.shield.lane_change.LaneChangeReason`'s values.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from rarl_safe.shield._np_ops import np_max, np_min

ADMITTED, ROAD, LEADER, FOLLOWER, CONFLICT, ROUTE, OBSTACLE = 1, 2, 3, 4, 5, 6, 7


@njit(cache=True, inline="always")
def _nearest(pairs: Any, side: Any, role: Any, gap: Any, ego: int, s: int,
             r: int) -> tuple[int, float]:  # pragma: no cover - compiled
    """``LateralRelations.nearest``: the first of the smallest gaps, or (-1, inf)."""
    best = -1
    for k in range(pairs.shape[0]):
        if pairs[k, 0] == ego and side[k] == s and role[k] == r and (
                best < 0 or gap[k] < gap[best]):
            best = k
    if best < 0:
        return -1, np.inf
    return pairs[best, 1], gap[best]


@njit(cache=True)
def lanes_kernel(egos: Any, proposal: Any, accel: Any, speed: Any, controlled: Any, d0: Any,
                 tau: Any, comfort: Any, lat_pairs: Any, lat_side: Any, lat_role: Any,
                 lat_gap: Any, allowed: Any, continues: Any, obstacle: Any, steps: int,
                 dt: float, speed_max: float, two_brake: float,
                 two_leader_brake: float) -> Any:  # pragma: no cover - compiled
    """(admitted, reason, margin, neighbour, extra pairs, extra gaps) of the proposals of
    ``egos`` (controlled, proposing, in index order), as ``admit_lane_changes`` decides them.
    ``d0``, ``tau``, ``comfort``: the risk schedule of every vehicle at its own risk."""
    n = speed.shape[0]
    admitted = np.zeros(n, dtype=np.int64)
    reason = np.zeros(n, dtype=np.int8)
    margin = np.full(n, np.nan)
    blocker = np.full(n, -1, dtype=np.int64)
    extra = np.empty((3 * egos.shape[0], 2), dtype=np.int64)
    extra_gap = np.empty(3 * egos.shape[0])
    n_extra = 0
    claimed = np.empty((egos.shape[0], 3), dtype=np.int64)
    n_claimed = 0
    changing = np.zeros(n, dtype=np.bool_)
    t = np.empty(steps + 1)
    v_ego = np.empty(steps + 1)
    x_ego = np.empty(steps + 1)
    for e in range(egos.shape[0]):
        i = egos[e]
        s = proposal[i]
        lead, lead_gap = _nearest(lat_pairs, lat_side, lat_role, lat_gap, i, s, 1)
        foll, foll_gap = _nearest(lat_pairs, lat_side, lat_role, lat_gap, i, s, -1)
        col = 1 if s > 0 else 0
        if not allowed[i, col]:
            reason[i] = ROAD
            continue
        if not continues[i, col]:
            reason[i] = ROUTE
            continue
        who = -1
        if lead >= 0 and changing[lead]:
            who = lead
        elif foll >= 0 and changing[foll]:
            who = foll
        k0, k1, k2 = lead, foll, (s if lead < 0 and foll < 0 else 0)
        taken = False
        for c in range(n_claimed):
            if claimed[c, 0] == k0 and claimed[c, 1] == k1 and claimed[c, 2] == k2:
                taken = True
        if who >= 0 or taken:
            reason[i], blocker[i] = CONFLICT, who
            continue
        # the manoeuvre on constant command (lane_change._ego_profile)
        v0, a = speed[i], accel[i]
        top = speed_max if speed_max >= v0 else v0
        for k in range(steps + 1):
            t[k] = k * dt
            x = v0 + a * t[k]
            lo = x if (x != x or x >= 0.0) else 0.0  # numpy's clip: max, then min
            v_ego[k] = lo if (lo != lo or lo < top) else top
        x_ego[0] = 0.0
        acc = 0.0
        for k in range(steps):
            acc += 0.5 * (v_ego[k + 1] + v_ego[k]) * dt
            x_ego[k + 1] = acc
        d0_i, tau_i = d0[i], tau[i]
        if lead >= 0:
            u = speed[lead]
            low = np.inf
            for k in range(steps + 1):
                v = v_ego[k]
                brake = v * v / two_brake - u * u / two_leader_brake
                need = d0_i + tau_i * v + np_max(brake, 0.0)
                low = np_min(low, lead_gap + u * t[k] - x_ego[k] - need)
            if low < 0.0:
                reason[i], margin[i], blocker[i] = LEADER, low, lead
                continue
        obstacle_gap = obstacle[i, col]
        finite_obstacle = abs(obstacle_gap) < np.inf
        if finite_obstacle:  # a stationary obstacle: the leader check with u = 0
            low = np.inf
            for k in range(steps + 1):
                v = v_ego[k]
                brake = v * v / two_brake - 0.0 * 0.0 / two_leader_brake
                need = d0_i + tau_i * v + np_max(brake, 0.0)
                low = np_min(low, obstacle_gap - x_ego[k] - need)
            if low < 0.0:
                reason[i], margin[i] = OBSTACLE, low
                continue
        if foll >= 0:
            v_f = speed[foll]
            two_comfort = 2.0 * comfort[i]
            own = 0.0
            if controlled[foll]:
                brake = v_f * v_f / two_brake - speed[i] * speed[i] / two_leader_brake
                own = foll_gap - (d0[foll] + tau[foll] * v_f
                                  + np_max(brake, 0.0))
            low = np.inf
            for k in range(steps + 1):
                v = v_ego[k]
                brake = v_f * v_f / two_comfort - v * v / two_comfort
                need = d0_i + tau_i * v_f + np_max(brake, 0.0)
                slack = foll_gap + x_ego[k] - v_f * t[k] - need
                if controlled[foll]:
                    slack = np_min(slack, own)
                low = np_min(low, slack)
            if low < 0.0:
                reason[i], margin[i], blocker[i] = FOLLOWER, low, foll
                continue
        admitted[i], reason[i] = s, ADMITTED
        claimed[n_claimed, 0], claimed[n_claimed, 1], claimed[n_claimed, 2] = k0, k1, k2
        n_claimed += 1
        changing[i] = True
        if lead >= 0:
            extra[n_extra, 0], extra[n_extra, 1], extra_gap[n_extra] = i, lead, lead_gap
            n_extra += 1
        if foll >= 0:
            extra[n_extra, 0], extra[n_extra, 1], extra_gap[n_extra] = foll, i, foll_gap
            n_extra += 1
        if finite_obstacle:
            extra[n_extra, 0], extra[n_extra, 1], extra_gap[n_extra] = i, -1, obstacle_gap
            n_extra += 1
    return admitted, reason, margin, blocker, extra[:n_extra].copy(), extra_gap[:n_extra].copy()

"""The observation matrix in one compiled pass (numba) over the scene's arrays.

:meth:`scenarios.observe.Observer.observe` calls :func:`fill_observations`; the layout of the
columns is documented in :mod:`scenarios.observe`. The kernel reproduces the former numpy
implementation value for value (``tests/scenarios/test_scenarios_observe_kernel.py`` compares
the two on random and real scenes): the same float64 arithmetic in the same order, numpy's
``minimum`` / ``maximum`` semantics (NaN propagates, the first argument wins ties), the first
row on ties of a nearest-relation search, and absent neighbour slots multiplied by 0.0 (so a
negative offset gives -0.0, as before). The trigonometry of the headings stays in numpy
(its ``sin`` / ``cos`` may differ from libm's in the last bit).
"""

from __future__ import annotations

import numpy as np
from numba import njit

N_FIXED = 26
N_NEIGHBOUR = 6


@njit(cache=True, inline="always")
def _mn(a: float, b: float) -> float:
    """``np.minimum`` for scalars: NaN propagates, ``a`` on ties."""
    if a <= b or a != a:
        return a
    return b


@njit(cache=True, inline="always")
def _mx(a: float, b: float) -> float:
    """``np.maximum`` for scalars: NaN propagates, ``a`` on ties."""
    if a >= b or a != a:
        return a
    return b


@njit(cache=True, inline="always")
def _better(v: float, best: float, have: bool) -> bool:
    """Whether ``v`` replaces the current best (``np.lexsort`` order: NaN last, first wins)."""
    if not have:
        return True
    if best != best:
        return v == v
    return v < best


@njit(cache=True)
def first_bad_index(n: int, ego: np.ndarray, pairs: np.ndarray, lat_pairs: np.ndarray,
                    conflicts: np.ndarray) -> tuple[int, int]:
    """(which array, row) of the first vehicle index outside the scene, (-1, -1) if none:
    0 ``ego``, 1 ``pairs`` (a negative leader is an obstacle), 2 ``lat_pairs``,
    3 ``conflicts``. The kernel does not check bounds, so
    :meth:`~scenarios.observe.Observer.observe` asks this first."""
    for r in range(ego.shape[0]):
        if not 0 <= ego[r] < n:
            return 0, r
    for m in range(pairs.shape[0]):
        if not (0 <= pairs[m, 0] < n and pairs[m, 1] < n):
            return 1, m
    for m in range(lat_pairs.shape[0]):
        if not (0 <= lat_pairs[m, 0] < n and 0 <= lat_pairs[m, 1] < n):
            return 2, m
    for m in range(conflicts.shape[0]):
        if not 0 <= conflicts[m, 0] < n:
            return 3, m
    return -1, -1


@njit(cache=True)
def fill_observations(
    out: np.ndarray, ego: np.ndarray, speed: np.ndarray, accel: np.ndarray,
    length: np.ndarray, lane_index: np.ndarray, lane_pos: np.ndarray, xy: np.ndarray,
    controlled: np.ndarray, n_lanes: np.ndarray, lane_len: np.ndarray, internal: np.ndarray,
    pairs: np.ndarray, gap: np.ndarray, kind: np.ndarray, overlap: np.ndarray,
    lat_pairs: np.ndarray, lat_side: np.ndarray, lat_role: np.ndarray, lat_gap: np.ndarray,
    conflicts: np.ndarray, conf_ego: np.ndarray, conf_foe: np.ndarray, conf_yield: np.ndarray,
    fx: np.ndarray, fy: np.ndarray, k: int, cap: float, range_m: float,
) -> None:
    """Fill ``out`` (A, 26 + 6 k) float64, zeros on entry, for the agents at rows ``ego``."""
    a, n = ego.shape[0], speed.shape[0]
    row_of = np.full(n, -1, np.int64)
    for r in range(a):
        row_of[ego[r]] = r
    for r in range(a):
        i = ego[r]
        out[r, 0], out[r, 1], out[r, 2] = speed[i], accel[i], length[i]
        out[r, 3], out[r, 4] = lane_index[i], n_lanes[r]
        out[r, 5] = _mn(_mx(lane_len[r] - lane_pos[i], 0.0), cap)
        out[r, 6] = internal[r]
        out[r, 7], out[r, 9], out[r, 10] = cap, cap, -1.0
        out[r, 12] = 1.0 if lane_index[i] + 1 < n_lanes[r] else 0.0
        out[r, 17] = 1.0 if lane_index[i] > 0 else 0.0
        out[r, 13], out[r, 15], out[r, 18], out[r, 20] = cap, cap, cap, cap
    # leaders (vehicle and stationary): nearest row per agent
    veh_best = np.full(a, -1, np.int64)
    virt_best = np.full(a, -1, np.int64)
    has_overlap = overlap.shape[0] == pairs.shape[0]
    for m in range(pairs.shape[0]):
        r = row_of[pairs[m, 0]]
        if r < 0:
            continue
        if pairs[m, 1] >= 0:
            b = veh_best[r]
            if _better(gap[m], gap[b] if b >= 0 else 0.0, b >= 0):
                veh_best[r] = m
            if has_overlap and overlap[m]:
                out[r, 11] = 1.0
        else:
            b = virt_best[r]
            if _better(gap[m], gap[b] if b >= 0 else 0.0, b >= 0):
                virt_best[r] = m
    for r in range(a):
        m = veh_best[r]
        if m >= 0:
            out[r, 7] = _mn(gap[m], cap)
            out[r, 8] = speed[pairs[m, 1]]
        m = virt_best[r]
        if m >= 0:
            out[r, 9] = _mn(gap[m], cap)
            out[r, 10] = kind[m]
    # adjacent lanes: nearest row per (agent, side, role)
    lat_best = np.full((a, 4), -1, np.int64)
    for m in range(lat_pairs.shape[0]):
        r = row_of[lat_pairs[m, 0]]
        if r < 0:
            continue
        slot = (0 if lat_side[m] == 1 else 2) + (0 if lat_role[m] == 1 else 1)
        b = lat_best[r, slot]
        if _better(lat_gap[m], lat_gap[b] if b >= 0 else 0.0, b >= 0):
            lat_best[r, slot] = m
    for r in range(a):
        for slot in range(4):
            m = lat_best[r, slot]
            if m >= 0:
                c = (13 if slot < 2 else 18) + (0 if slot % 2 == 0 else 2)
                out[r, c] = _mn(lat_gap[m], cap)
                out[r, c + 1] = speed[lat_pairs[m, 1]] - speed[ego[r]]
    # junction conflicts: count, nearest point, must yield
    conf_best = np.full(a, -1, np.int64)
    any_conf = False
    for m in range(conflicts.shape[0]):
        r = row_of[conflicts[m, 0]]
        if r < 0:
            continue
        any_conf = True
        out[r, 22] += 1.0
        b = conf_best[r]
        if _better(conf_ego[m], conf_ego[b] if b >= 0 else 0.0, b >= 0):
            conf_best[r] = m
        if conf_yield[m]:
            out[r, 25] = 1.0
    for r in range(a):
        m = conf_best[r]
        if not any_conf:
            out[r, 23], out[r, 24] = cap, cap
        elif m >= 0:
            out[r, 23] = _mn(conf_ego[m], cap)
            out[r, 24] = _mn(_mx(conf_foe[m], -cap), cap)
    if k == 0 or n < 2:
        return
    _neighbours(out, ego, speed, length, xy, controlled, fx, fy, min(k, n - 1), range_m)


@njit(cache=True)
def _neighbours(out: np.ndarray, ego: np.ndarray, speed: np.ndarray, length: np.ndarray,
                xy: np.ndarray, controlled: np.ndarray, fx: np.ndarray, fy: np.ndarray,
                kk: int, range_m: float) -> None:
    """The ``kk`` nearest vehicles by squared distance (first index on ties), nearest first."""
    n = speed.shape[0]
    near = np.empty(kk, np.int64)
    dsel = np.empty(kk)
    r2 = range_m ** 2
    for r in range(ego.shape[0]):
        i = ego[r]
        got = 0
        for j in range(n):
            if j == i:
                continue
            dx, dy = xy[j, 0] - xy[i, 0], xy[j, 1] - xy[i, 1]
            d2 = dx * dx + dy * dy
            if got == kk and not d2 < dsel[kk - 1]:
                continue
            p = got if got < kk else kk - 1
            while p > 0 and d2 < dsel[p - 1]:
                near[p], dsel[p] = near[p - 1], dsel[p - 1]
                p -= 1
            near[p], dsel[p] = j, d2
            if got < kk:
                got += 1
        for s in range(got):
            j = near[s]
            dx, dy = xy[j, 0] - xy[i, 0], xy[j, 1] - xy[i, 1]
            w = 1.0 if dsel[s] <= r2 else 0.0
            c = N_FIXED + s * N_NEIGHBOUR
            out[r, c] = 1.0 * w
            out[r, c + 1] = (dx * fx[r] + dy * fy[r]) * w
            out[r, c + 2] = (-dx * fy[r] + dy * fx[r]) * w
            out[r, c + 3] = (speed[j] - speed[i]) * w
            out[r, c + 4] = length[j] * w
            out[r, c + 5] = (1.0 if controlled[j] else 0.0) * w

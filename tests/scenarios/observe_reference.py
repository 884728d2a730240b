"""The former numpy implementation of :meth:`scenarios.observe.Observer.observe`, kept as the
reference the compiled kernel (:mod:`scenarios.observe_kernel`) is tested against."""

from __future__ import annotations

import numpy as np

from scenarios.observe import _FIXED, NEIGHBOUR_NAMES, Observer, _nearest
from scenarios.sumo.scene import Scene


def reference_observe(self: Observer, sc: Scene, ego: np.ndarray) -> np.ndarray:
    a, n, cap = len(ego), sc.n, self.range_m
    out = np.zeros((a, self.size), dtype=np.float64)
    if a == 0:
        return out.astype(np.float32)
    row_of = np.full(n, -1, dtype=np.int64)
    row_of[ego] = np.arange(a)
    v = sc.speed_mps
    lane = self.lane_features(sc, ego)
    out[:, 0], out[:, 1], out[:, 2] = v[ego], sc.accel_mps2[ego], sc.length_m[ego]
    out[:, 3], out[:, 4] = sc.lane_index[ego], lane[:, 0]
    out[:, 5] = np.minimum(np.maximum(lane[:, 1] - sc.lane_pos_m[ego], 0.0), cap)
    out[:, 6] = lane[:, 2]
    # leaders and stationary obstacles
    out[:, 7], out[:, 9], out[:, 10] = cap, cap, -1.0
    if sc.pairs.size:
        r = row_of[sc.pairs[:, 0]]
        sel = r >= 0
        is_veh = sel & (sc.pairs[:, 1] >= 0)
        if is_veh.any():
            idx = np.flatnonzero(is_veh)
            uk, best = _nearest(r[idx], sc.gap_m[idx])
            rows = idx[best]
            out[uk, 7] = np.minimum(sc.gap_m[rows], cap)
            out[uk, 8] = v[sc.pairs[rows, 1]]
            if sc.overlap.size:
                hit = r[is_veh & sc.overlap]
                out[hit, 11] = 1.0
        virt = sel & (sc.pairs[:, 1] < 0)
        if virt.any():
            idx = np.flatnonzero(virt)
            uk, best = _nearest(r[idx], sc.gap_m[idx])
            out[uk, 9] = np.minimum(sc.gap_m[idx[best]], cap)
            out[uk, 10] = sc.pair_kind[idx[best]]
    # adjacent lanes: (left, right) x (lane exists, leader gap, dv, follower gap, dv)
    li = sc.lane_index[ego]
    out[:, 12], out[:, 17] = (li + 1 < lane[:, 0]), (li > 0)
    out[:, [13, 15, 18, 20]] = cap
    # rows of vehicles that are not observed here (a controlled vehicle outside ``ego``)
    # are skipped, as for the leaders above (row -1 would index the last row or fail)
    lat = (np.flatnonzero(row_of[sc.lat_pairs[:, 0]] >= 0) if sc.lat_pairs.size
           else np.zeros(0, dtype=np.int64))
    if len(lat):
        r = row_of[sc.lat_pairs[lat, 0]]
        other = sc.lat_pairs[lat, 1]
        base = (np.where(sc.lat_side[lat] == 1, 13, 18)
                + np.where(sc.lat_role[lat] == 1, 0, 2))
        uk, best = _nearest(r * 32 + base, sc.lat_gap_m[lat])
        rr, cc = uk // 32, uk % 32
        out[rr, cc] = np.minimum(sc.lat_gap_m[lat][best], cap)
        out[rr, cc + 1] = v[other[best]] - v[ego[rr]]
    # junction conflicts
    con = (np.flatnonzero(row_of[sc.conflicts[:, 0]] >= 0) if sc.conflicts.size
           else np.zeros(0, dtype=np.int64))
    if len(con):
        r = row_of[sc.conflicts[con, 0]]
        out[:, 22] = np.bincount(r, minlength=a)
        uk, best = _nearest(r, sc.conflict_ego_dist_m[con])
        out[uk, 23] = np.minimum(sc.conflict_ego_dist_m[con][best], cap)
        out[uk, 24] = np.clip(sc.conflict_foe_dist_m[con][best], -cap, cap)
        y = r[sc.conflict_ego_yields[con]]
        out[y, 25] = 1.0
    else:
        out[:, 23], out[:, 24] = cap, cap
    _reference_neighbours(self, sc, ego, out)
    return out.astype(np.float32)


def _reference_neighbours(self: Observer, sc: Scene, ego: np.ndarray,
                          out: np.ndarray) -> None:
    k, n, a = self.k, sc.n, len(ego)
    if k == 0 or n < 2:
        return
    x, y = sc.xy_m[:, 0], sc.xy_m[:, 1]
    dx = x[None, :] - x[ego][:, None]  # (A, N) offsets to every vehicle
    dy = y[None, :] - y[ego][:, None]
    dist2 = dx * dx + dy * dy
    dist2[np.arange(a), ego] = np.inf
    kk = min(k, n - 1)
    rows = np.arange(a)[:, None]
    near = np.argpartition(dist2, kk - 1, axis=1)[:, :kk] if kk < n - 1 else (
        np.argsort(dist2, axis=1)[:, :kk])
    dsel = dist2[rows, near]
    order = np.argsort(dsel, axis=1)
    near, dsel = near[rows, order], dsel[rows, order]
    dxn, dyn = dx[rows, near], dy[rows, near]  # (A, kk)
    h = sc.heading_deg[ego]
    theta = np.deg2rad(np.where(np.isnan(h), 90.0, h))
    fx, fy = np.sin(theta)[:, None], np.cos(theta)[:, None]  # SUMO: 0 = north, clockwise
    block = np.empty((a, kk, len(NEIGHBOUR_NAMES)))
    block[:, :, 0] = 1.0
    block[:, :, 1] = dxn * fx + dyn * fy  # forward
    block[:, :, 2] = -dxn * fy + dyn * fx  # left
    block[:, :, 3] = sc.speed_mps[near] - sc.speed_mps[ego][:, None]
    block[:, :, 4] = sc.length_m[near]
    block[:, :, 5] = sc.controlled[near]
    block *= (dsel <= self.range_m ** 2)[:, :, None]  # absent beyond range: zeros
    out[:, _FIXED:_FIXED + kk * len(NEIGHBOUR_NAMES)] = block.reshape(a, -1)

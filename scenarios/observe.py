"""Per-agent observations, vectorised over the controlled vehicles of a scene.

One float32 row per agent, fixed size ``obs_size(k)`` = 26 + 6 k (raw SI units, distances
capped at ``range_m``; ``OBS_NAMES`` names every column):

* ego (7): speed [m/s], acceleration over the last step [m/s²], length [m], lane index
  (0 = rightmost), lanes on its edge, distance to the end of its lane [m], inside a
  junction (0/1);
* leader (5): gap to the nearest vehicle leader [m] (``range_m`` if none), that leader's
  speed [m/s], gap to the nearest stationary obstacle [m], its ``ObstacleKind`` (-1 if none),
  overlap with a leader (0/1, the bridge reported a negative gap);
* lanes (2 x 5, left then right): lane exists (0/1), gap to the leader on it [m], leader
  speed - ego speed [m/s], gap to the follower on it [m], follower speed - ego speed [m/s];
* junction (4): number of junction conflicts, ego distance to the nearest conflict point [m],
  the foe's distance to it [m], the ego must yield there (0/1);
* k nearest neighbours (k x 6) by distance between front bumpers, nearest first:
  present (0/1), forward and left offsets in the ego frame [m], speed - ego speed [m/s],
  length [m], controlled (0/1); absent slots (fewer than k within ``range_m``) are zeros.
"""

from __future__ import annotations

import numpy as np

from scenarios.sumo.lanes import scene_lanes
from scenarios.sumo.netinfo import NetInfo
from scenarios.sumo.scene import Scene

EGO_NAMES = ("speed_mps", "accel_mps2", "length_m", "lane_index", "lanes_on_edge",
             "lane_remaining_m", "in_junction")
LEADER_NAMES = ("leader_gap_m", "leader_speed_mps", "obstacle_gap_m", "obstacle_kind",
                "leader_overlap")
LANE_NAMES = tuple(f"{side}_{name}" for side in ("left", "right") for name in
                   ("lane_exists", "leader_gap_m", "leader_dv_mps", "follower_gap_m",
                    "follower_dv_mps"))
JUNCTION_NAMES = ("n_conflicts", "conflict_ego_dist_m", "conflict_foe_dist_m", "must_yield")
NEIGHBOUR_NAMES = ("present", "forward_m", "left_m", "dv_mps", "length_m", "controlled")
_FIXED = len(EGO_NAMES) + len(LEADER_NAMES) + len(LANE_NAMES) + len(JUNCTION_NAMES)


def obs_size(k: int) -> int:
    return _FIXED + len(NEIGHBOUR_NAMES) * k


def obs_names(k: int) -> tuple[str, ...]:
    nb = tuple(f"nb{j}_{name}" for j in range(k) for name in NEIGHBOUR_NAMES)
    return EGO_NAMES + LEADER_NAMES + LANE_NAMES + JUNCTION_NAMES + nb


def _nearest(key: np.ndarray, value: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique keys and, per key, the index (into ``key``) of its smallest ``value`` (the
    first such index on ties)."""
    order = np.lexsort((value, key))
    ks = key[order]
    first = np.empty(len(ks), dtype=bool)
    first[:1] = True
    np.not_equal(ks[1:], ks[:-1], out=first[1:])
    return ks[first], order[first]


class Observer:
    """Builds the (A, obs_size) matrix of a scene for the agents at scene indices ``ego``."""

    def __init__(self, net: NetInfo, k: int = 6, range_m: float = 100.0) -> None:
        self.net, self.k, self.range_m = net, k, range_m
        self.size = obs_size(k)
        self._lane_feats: dict[str, tuple[float, float, float]] = {}

    def _lane(self, lane: str) -> tuple[float, float, float]:
        """(lanes on edge, lane length, in junction) of a lane, cached."""
        got = self._lane_feats.get(lane)
        if got is None:
            edge = lane.rsplit("_", 1)[0]
            got = (float(self.net.edge_lanes.get(edge, 1)), self.net.lane_length.get(lane, 0.0),
                   float(lane.startswith(":")))
            self._lane_feats[lane] = got
        return got

    def lane_features(self, sc: Scene, idx: np.ndarray) -> np.ndarray:
        """(len(idx), 3) lanes on the edge, lane length, in a junction of scene vehicles."""
        got = scene_lanes(sc)
        if got is not None:
            tab, codes = got
            c = codes[idx]
            return np.stack([tab.n_lanes[c].astype(float), tab.length[c],
                             tab.internal[c].astype(float)], axis=1)
        return np.array([self._lane(sc.lane_ids[int(i)]) for i in idx],
                        dtype=float).reshape(len(idx), 3)

    def observe(self, sc: Scene, ego: np.ndarray) -> np.ndarray:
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
        self._neighbours(sc, ego, out)
        return out.astype(np.float32)

    def _neighbours(self, sc: Scene, ego: np.ndarray, out: np.ndarray) -> None:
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

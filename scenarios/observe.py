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

from scenarios.observe_kernel import fill_observations, first_bad_index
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
        """(len(ego), size) float32 observations of the agents at scene rows ``ego``."""
        ego = np.ascontiguousarray(ego, dtype=np.int64)
        a = len(ego)
        out = np.zeros((a, self.size), dtype=np.float64)
        if a == 0:
            return out.astype(np.float32)
        f64, i64, n = np.float64, np.int64, sc.n
        pairs, lat_pairs, conflicts = _rows(sc.pairs), _rows(sc.lat_pairs), _rows(sc.conflicts)
        _check_scene(sc, ego, pairs, lat_pairs, conflicts)
        got = scene_lanes(sc)
        if got is not None:  # the world's lane table: columns by the lane codes
            codes = got[1][ego]
            n_lanes, lane_len = got[0].n_lanes[codes].astype(float), got[0].length[codes]
            internal = got[0].internal[codes].astype(float)
        else:
            lane = self.lane_features(sc, ego)
            n_lanes, lane_len, internal = lane[:, 0], lane[:, 1], lane[:, 2]
        h = sc.heading_deg[ego] if sc.heading_deg.size else np.full(a, np.nan)
        theta = np.deg2rad(np.where(np.isnan(h), 90.0, h))
        fill_observations(
            out, ego, _c(sc.speed_mps, f64), _c(sc.accel_mps2, f64), _c(sc.length_m, f64),
            _c(sc.lane_index, i64), _c(sc.lane_pos_m, f64), _c(sc.xy_m, f64).reshape(n, 2),
            _c(sc.controlled, np.bool_), _c(n_lanes, f64), _c(lane_len, f64),
            _c(internal, f64), pairs, _c(sc.gap_m, f64), _c(sc.pair_kind, np.int8),
            _c(sc.overlap, np.bool_), lat_pairs, _c(sc.lat_side, np.int8),
            _c(sc.lat_role, np.int8), _c(sc.lat_gap_m, f64), conflicts,
            _c(sc.conflict_ego_dist_m, f64), _c(sc.conflict_foe_dist_m, f64),
            _c(sc.conflict_ego_yields, np.bool_), np.sin(theta), np.cos(theta), self.k,
            float(self.range_m), float(self.range_m))
        return out.astype(np.float32)


_PER_VEHICLE = ("speed_mps", "accel_mps2", "length_m", "lane_index", "lane_pos_m", "xy_m",
                "controlled")
_PER_ROW = (("pairs", ("gap_m", "pair_kind")),
            ("lat_pairs", ("lat_side", "lat_role", "lat_gap_m")),
            ("conflicts", ("conflict_ego_dist_m", "conflict_foe_dist_m",
                           "conflict_ego_yields")))


def _check_scene(sc: Scene, ego: np.ndarray, pairs: np.ndarray, lat_pairs: np.ndarray,
                 conflicts: np.ndarray) -> None:
    """The compiled kernel reads without bounds checks: a scene whose arrays disagree in
    length, or whose rows name a vehicle outside it, is refused here, naming the field."""
    n = sc.n
    for name in _PER_VEHICLE:
        if len(getattr(sc, name)) != n:
            raise ValueError(f"Scene.{name} has {len(getattr(sc, name))} rows for {n} vehicles")
    if sc.heading_deg.size and len(sc.heading_deg) != n:
        raise ValueError(f"Scene.heading_deg has {len(sc.heading_deg)} rows for {n} vehicles")
    for (rel, cols), arr in zip(_PER_ROW, (pairs, lat_pairs, conflicts), strict=True):
        for col in cols:
            if len(getattr(sc, col)) != len(arr):
                raise ValueError(f"Scene.{col} has {len(getattr(sc, col))} rows for "
                                 f"{len(arr)} rows of Scene.{rel}")
    which, row = first_bad_index(n, ego, pairs, lat_pairs, conflicts)
    if which >= 0:
        name = ("ego", "Scene.pairs", "Scene.lat_pairs", "Scene.conflicts")[which]
        value = ego[row] if which == 0 else (pairs, lat_pairs, conflicts)[which - 1][row]
        raise ValueError(f"{name}[{row}] = {np.asarray(value).tolist()} names a vehicle "
                         f"outside the scene of {n}")


def _c(x: np.ndarray, dtype: type) -> np.ndarray:
    """``x`` as a contiguous 1-D array of ``dtype`` (itself when it already is one)."""
    if x.dtype == dtype and x.ndim == 1 and x.flags.c_contiguous:
        return x
    return np.ascontiguousarray(x, dtype=dtype).reshape(-1)


def _rows(x: np.ndarray) -> np.ndarray:
    """(R, 2) int64 rows of a relation array (an empty one of any shape gives (0, 2))."""
    if x.dtype == np.int64 and x.ndim == 2 and x.shape[1] == 2 and x.flags.c_contiguous:
        return x
    return np.ascontiguousarray(x, dtype=np.int64).reshape(-1, 2)

"""What a vehicle can observe about its traffic context, per vehicle and step (docs/risk.md).

The recogniser (:mod:`rarl_safe.risk.context`) maps these to the eight context labels of the
SUMO bridge. Inputs are the :class:`~rarl_safe.risk.scene.RiskScene` arrays plus, where the
scene has them (the SUMO ``Scene`` does), ``pair_kind`` (what each leader row is: a vehicle,
a red/yellow light, a pedestrian crossing, a junction conflict point, a lane end, a blocked
exit), ``lane_ids`` (to tell a lane change from a change of edge, and a junction-internal
lane from a road), ``lat_pairs`` (neighbours on the adjacent lanes) and ``conflicts`` with
``conflict_ego_dist_m`` (vehicles whose junction paths cross the ego's ahead, whether or not
the ego yields to them). Without them every stationary obstacle counts as "other", lane
changes are read from the lane index alone and there are no lateral neighbours, junctions or
conflicts. Own history (heading, lane) is kept per vehicle id.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.scene import CheckedScene
from rarl_safe.risk.tracking import realign

FloatArray = NDArray[np.float64]

#: Values of ``scenarios.sumo.context.ObstacleKind`` (kept here: rarl_safe.risk reads only
#: the numbers, so that a replayed scene without the SUMO bridge can supply them too).
KIND_VEHICLE, KIND_RED, KIND_YELLOW, KIND_PEDESTRIAN = 0, 1, 2, 3
KIND_CONFLICT, KIND_LANE_END, KIND_EXIT_BLOCKED = 4, 5, 6
#: Label names, in the order of ``scenarios.sumo.context.Context``.
CONTEXT_NAMES: tuple[str, ...] = (
    "free_flow", "car_following", "lane_change", "on_ramp_merge", "yielding_at_junction",
    "roundabout_entry", "stopped_at_red_light", "pedestrian_crossing_ahead")

CONTEXT_FEATURE_NAMES: tuple[str, ...] = (
    "speed_mps",
    "accel_mps2",
    "leader_headway_s",  # (gap - 5 m) / speed to the closest vehicle leader, capped
    "leader_gap_m",
    "light_gap_m",  # red or yellow light stop line ahead
    "pedestrian_gap_m",
    "yield_gap_m",  # junction conflict point or blocked exit ahead
    "lane_end_gap_m",
    "other_obstacle_gap_m",  # a stationary obstacle of unknown kind
    "since_lane_change_s",
    "yaw_rate_radps",  # |heading change| / dt, heading from the front bumper's motion
    "lateral_neighbours",
    "lane_index",
    # junction geometry ahead: what tells a roundabout entry (no priority over the ring
    # traffic, a curved entry lane) from car following when no foe is yielded to yet
    "conflict_point_m",  # closest conflict point with any foe, yielding or not
    "conflict_foes",  # number of foes whose junction paths cross the ego's ahead
    "in_junction",  # 1 on a junction-internal lane (lane id starting with ":")
    # distance to the end of the lane (where junctions are), from lane lengths learned
    # online: the farthest position at which a tracked vehicle was last seen on a lane id
    "lane_remaining_m",
)
#: The first 13 features: what recognisers fitted before the junction features read.
LEGACY_CONTEXT_FEATURE_NAMES: tuple[str, ...] = CONTEXT_FEATURE_NAMES[:13]
GAP_CAP_M = 150.0
FOES_CAP = 10.0
HEADWAY_CAP_S = 10.0
SINCE_CAP_S = 10.0


def _min_gap_by_row(n: int, follower: NDArray[np.int64], gap: FloatArray) -> FloatArray:
    out = np.full(n, GAP_CAP_M)
    np.minimum.at(out, follower, np.minimum(gap, GAP_CAP_M))
    return out


class ContextFeatureTracker:
    """Computes :data:`CONTEXT_FEATURE_NAMES`; keeps each vehicle's heading and lane history."""

    def __init__(self, dt_s: float = 0.1) -> None:
        self.dt_s = dt_s
        self.ids: tuple[str, ...] = ()
        self.xy_m = np.zeros((0, 2))
        self.heading_rad = np.zeros(0)
        self.yaw_rate_radps = np.zeros(0)
        self.lane_key: list[str] = []
        self.lane_index = np.zeros(0, dtype=np.int64)
        self.since_lc_s = np.zeros(0)
        self.lane_full: list[str] = []
        self.lane_pos_m = np.zeros(0)
        self.lane_length_m: dict[str, float] = {}
        """Learned lane lengths: the farthest position a vehicle was last seen at on a lane
        id before it left it (lane ids of one network; kept across episodes)."""

    def extract(self, checked: CheckedScene, raw: object) -> FloatArray:
        """(N, C) context features of this step; ``raw`` is the scene object itself (read for
        the optional ``pair_kind``, ``lane_ids`` and ``lat_pairs``). Call once per step."""
        n = checked.n
        pairs, gap = checked.pairs, checked.gap_m
        kind_attr = getattr(raw, "pair_kind", None)
        kind = (np.asarray(kind_attr, dtype=np.int64).reshape(-1) if kind_attr is not None
                and np.size(kind_attr) == pairs.shape[0]
                else np.where(pairs[:, 1] >= 0, KIND_VEHICLE, -1))
        kind = np.where(pairs[:, 1] >= 0, KIND_VEHICLE, kind)  # a vehicle row is a vehicle
        follower = pairs[:, 0]
        speed = checked.speed_mps

        def gap_of(*kinds: int) -> FloatArray:
            sel = np.isin(kind, kinds)
            return _min_gap_by_row(n, follower[sel], gap[sel])

        leader_gap = gap_of(KIND_VEHICLE)
        headway = np.where(leader_gap < GAP_CAP_M,
                           (leader_gap - 5.0) / np.maximum(speed, 0.1), HEADWAY_CAP_S)
        lat_attr = getattr(raw, "lat_pairs", None)
        lateral = np.zeros(n)
        if lat_attr is not None and np.size(lat_attr):
            lat = np.asarray(lat_attr, dtype=np.int64).reshape(-1, 2)
            np.add.at(lateral, lat[lat[:, 0] < n, 0], 1.0)
        yaw, since, in_junction, remaining = self._history(checked, raw)
        conflict_m, foes = _conflicts(n, raw)
        return np.stack([
            speed, checked.accel_mps2, np.clip(headway, -HEADWAY_CAP_S, HEADWAY_CAP_S),
            leader_gap, gap_of(KIND_RED, KIND_YELLOW), gap_of(KIND_PEDESTRIAN),
            gap_of(KIND_CONFLICT, KIND_EXIT_BLOCKED), gap_of(KIND_LANE_END), gap_of(-1),
            since, yaw, lateral, checked.lane_index.astype(float), conflict_m, foes,
            in_junction, remaining], axis=1)

    def _history(self, checked: CheckedScene, raw: object,
                 ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        n = checked.n
        pos_attr = getattr(raw, "lane_pos_m", None)
        pos = (np.asarray(pos_attr, dtype=float).reshape(-1) if pos_attr is not None
               and np.size(pos_attr) == n else np.full(n, np.nan))
        lane_attr = getattr(raw, "lane_ids", None)
        lanes = ([str(s) for s in lane_attr] if lane_attr is not None and len(lane_attr) == n
                 else [""] * n)
        keys = [s.rsplit("_", 1)[0] for s in lanes]
        in_junction = np.array([s[:1] == ":" for s in lanes], dtype=float).reshape(n)
        kept_new, kept_old, _ = realign(self.ids, checked.ids)
        heading = np.zeros(n)
        yaw = np.zeros(n)
        since = np.full(n, SINCE_CAP_S)
        prev_lane = np.full(n, -1, dtype=np.int64)
        prev_key = [""] * n
        if kept_new.size:
            step = checked.xy_m[kept_new] - self.xy_m[kept_old]
            moved = np.hypot(step[:, 0], step[:, 1]) > 0.05
            new_heading = np.where(moved, np.arctan2(step[:, 1], step[:, 0]),
                                   self.heading_rad[kept_old])
            turn = np.abs((new_heading - self.heading_rad[kept_old] + np.pi) % (2 * np.pi)
                          - np.pi)
            # a vehicle's first motion gives a heading, not a turn; smooth over ~0.5 s
            raw_rate = np.where(moved & (self.since_lc_s[kept_old] >= 0.0), turn / self.dt_s,
                                0.0)
            heading[kept_new] = new_heading
            yaw[kept_new] = 0.8 * self.yaw_rate_radps[kept_old] + 0.2 * raw_rate
            since[kept_new] = np.minimum(self.since_lc_s[kept_old] + self.dt_s, SINCE_CAP_S)
            prev_lane[kept_new] = self.lane_index[kept_old]
            lengths, old_pos = self.lane_length_m, self.lane_pos_m.tolist()
            for i, j in zip(kept_new.tolist(), kept_old.tolist(), strict=True):
                prev_key[i] = self.lane_key[j]
                left = self.lane_full[j]
                if left != lanes[i] and left and math.isfinite(old_pos[j]):
                    lengths[left] = max(lengths.get(left, 0.0), old_pos[j])
        changed = (prev_lane >= 0) & (prev_lane != checked.lane_index) & np.array(
            [a == b for a, b in zip(keys, prev_key, strict=True)], dtype=bool)
        since[changed] = 0.0
        self.ids, self.xy_m, self.heading_rad = checked.ids, checked.xy_m.copy(), heading
        self.yaw_rate_radps, self.lane_key = yaw, keys
        self.lane_index, self.since_lc_s = checked.lane_index.copy(), since
        self.lane_full, self.lane_pos_m = lanes, pos
        known = [self.lane_length_m.get(s, math.nan) for s in lanes]
        remaining = np.asarray(known, dtype=float).reshape(n) - pos
        remaining = np.where(np.isfinite(remaining), np.clip(remaining, 0.0, GAP_CAP_M),
                             GAP_CAP_M)
        return np.minimum(yaw, 2.0), since, in_junction, remaining


def _conflicts(n: int, raw: object) -> tuple[FloatArray, FloatArray]:
    """Per vehicle: distance [m] to its closest junction conflict point (capped) and the number
    of foes whose paths cross its own ahead (capped), from the scene's optional ``conflicts``
    (C, 2) [ego, foe] and ``conflict_ego_dist_m`` (C,)."""
    dist = np.full(n, GAP_CAP_M)
    foes = np.zeros(n)
    rows, ego_m = getattr(raw, "conflicts", None), getattr(raw, "conflict_ego_dist_m", None)
    if rows is None or ego_m is None or np.size(rows) == 0:
        return dist, foes
    pairs = np.asarray(rows, dtype=np.int64).reshape(-1, 2)
    d = np.asarray(ego_m, dtype=float).reshape(-1)
    if d.shape[0] != pairs.shape[0]:
        raise ValueError(f"conflict_ego_dist_m has {d.shape[0]} entries for "
                         f"{pairs.shape[0]} conflicts rows")
    ego = pairs[:, 0]
    ok = (ego >= 0) & (ego < n) & np.isfinite(d)
    np.minimum.at(dist, ego[ok], np.clip(d[ok], 0.0, GAP_CAP_M))
    if ok.any():  # one count per distinct foe (a foe may cross the ego's path twice)
        distinct = np.unique(pairs[ok], axis=0)
        np.add.at(foes, distinct[:, 0], 1.0)
    return dist, np.minimum(foes, FOES_CAP)

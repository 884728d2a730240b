"""Ground-truth driving-context labels per controlled vehicle per step."""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Context(IntEnum):
    FREE_FLOW = 0
    CAR_FOLLOWING = 1
    LANE_CHANGE = 2
    ON_RAMP_MERGE = 3
    YIELDING_AT_JUNCTION = 4
    ROUNDABOUT_ENTRY = 5
    STOPPED_AT_RED_LIGHT = 6
    PEDESTRIAN_CROSSING_AHEAD = 7


class ObstacleKind(IntEnum):
    """What a row of ``Scene.pairs`` stands for."""

    VEHICLE = 0
    RED_LIGHT = 1
    YELLOW_LIGHT = 2
    PEDESTRIAN = 3
    CONFLICT = 4
    LANE_END = 5  # end of a lane with no connection to the route's next edge
    EXIT_BLOCKED = 6  # stop line of a junction whose exit lane has no room (keep clear)


# Thresholds (documented in docs/scenarios.md).
NEAR_M = 50.0  # red light / pedestrian / yield obstacle counts as "ahead" within this gap
FOLLOW_GAP_S = 3.0  # car-following if the leader gap is below 5 m + 3 s * speed
LANE_CHANGE_WINDOW_S = 2.0  # lane-change context lasts this long after the lane index changes


def label_contexts(
    n: int,
    speed: np.ndarray,
    pairs: np.ndarray,
    gap: np.ndarray,
    kind: np.ndarray,
    on_merge_lane: np.ndarray,
    roundabout_entry: np.ndarray,
    since_lane_change_s: np.ndarray,
    controlled: np.ndarray,
) -> np.ndarray:
    """Labels (N,) int8, -1 for uncontrolled vehicles; the most specific context wins."""
    lab = np.zeros(n, dtype=np.int8)
    if n == 0:
        return lab
    # rank of each rule in the order above (a later rule wins: the highest rank applies)
    rank = np.zeros(n, dtype=np.int8)
    if pairs.size:
        fol = pairs[:, 0]
        row_rank = _KIND_RANK[kind]
        lim = np.where(row_rank == 1, 5.0 + FOLLOW_GAP_S * speed[fol], NEAR_M)
        ok = gap < lim
        np.maximum.at(rank, fol[ok], row_rank[ok])
    rank = np.maximum(rank, np.where(roundabout_entry, 4, np.where(
        on_merge_lane, 3, np.where(since_lane_change_s < LANE_CHANGE_WINDOW_S, 2, 0))))
    lab = _RANK_CONTEXT[rank]
    lab[~controlled] = -1
    return lab


# rule ranks: 1 car-following, 2 lane-change, 3 on-ramp merge, 4 roundabout entry, 5 yielding,
# 6 pedestrian crossing ahead, 7 stopped at a red light
_RANK_CONTEXT = np.array([Context.FREE_FLOW, Context.CAR_FOLLOWING, Context.LANE_CHANGE,
                          Context.ON_RAMP_MERGE, Context.ROUNDABOUT_ENTRY,
                          Context.YIELDING_AT_JUNCTION, Context.PEDESTRIAN_CROSSING_AHEAD,
                          Context.STOPPED_AT_RED_LIGHT], dtype=np.int8)
_KIND_RANK = np.zeros(max(ObstacleKind) + 1, dtype=np.int8)
_KIND_RANK[[ObstacleKind.VEHICLE, ObstacleKind.CONFLICT, ObstacleKind.EXIT_BLOCKED,
            ObstacleKind.PEDESTRIAN, ObstacleKind.RED_LIGHT, ObstacleKind.YELLOW_LIGHT]] = (
    1, 5, 5, 6, 7, 7)

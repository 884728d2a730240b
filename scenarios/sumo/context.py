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
    fol = pairs[:, 0] if pairs.size else np.zeros(0, dtype=np.int64)

    def has(kinds: tuple[ObstacleKind, ...], limit: np.ndarray | float) -> np.ndarray:
        out = np.zeros(n, dtype=bool)
        if fol.size == 0:
            return out
        sel = kind == int(kinds[0])
        for k in kinds[1:]:
            sel |= kind == int(k)
        lim = limit[fol] if isinstance(limit, np.ndarray) else limit
        sel &= gap < lim
        out[fol[sel]] = True
        return out

    follow_lim = 5.0 + FOLLOW_GAP_S * speed
    rules: list[tuple[Context, np.ndarray]] = [
        (Context.CAR_FOLLOWING, has((ObstacleKind.VEHICLE,), follow_lim)),
        (Context.LANE_CHANGE, since_lane_change_s < LANE_CHANGE_WINDOW_S),
        (Context.ON_RAMP_MERGE, on_merge_lane),
        (Context.ROUNDABOUT_ENTRY, roundabout_entry),
        (Context.YIELDING_AT_JUNCTION,
         has((ObstacleKind.CONFLICT, ObstacleKind.EXIT_BLOCKED), NEAR_M)),
        (Context.PEDESTRIAN_CROSSING_AHEAD, has((ObstacleKind.PEDESTRIAN,), NEAR_M)),
        (Context.STOPPED_AT_RED_LIGHT,
         has((ObstacleKind.RED_LIGHT, ObstacleKind.YELLOW_LIGHT), NEAR_M)),
    ]
    for ctx, mask in rules:  # later rules override earlier ones
        lab[mask] = int(ctx)
    lab[~controlled] = -1
    return lab

"""One call per step gives the scene as arrays ready for the shield.

Vehicles are indexed 0..N-1 in SUMO's order for the step. Leader relations are rows of
``pairs`` = [follower index, leader index] with bumper-to-bumper ``gap_m``; leader index -1 is a
stationary virtual obstacle (stop line of a red/yellow light, occupied pedestrian crossing ahead,
junction conflict point the vehicle must yield at, end of a lane that does not lead on the
route's next edge, stop line of a junction whose exit is blocked) and the gap is the distance
to it; ``pair_kind`` says which (:class:`~scenarios.sumo.context.ObstacleKind`). Virtual
obstacles are produced for controlled vehicles only (SUMO's own models handle the humans).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from scenarios.sumo.context import ObstacleKind

# TraCI variable codes (traci.constants), kept here so importing needs no SUMO package.
VAR_SPEED, VAR_ROAD_ID, VAR_LANE_ID, VAR_LANE_INDEX = 64, 80, 81, 82
VAR_LANEPOSITION, VAR_POSITION, VAR_ACCELERATION, VAR_LEADER = 86, 66, 114, 104
VAR_ROUTE_INDEX, VAR_ANGLE = 105, 67
BASE_VARS: tuple[int, ...] = (VAR_SPEED, VAR_ROAD_ID, VAR_LANE_ID, VAR_LANE_INDEX,
                              VAR_LANEPOSITION, VAR_POSITION, VAR_ACCELERATION)


def _i2(rows: list[tuple[int, int]]) -> np.ndarray:
    return np.array(rows, dtype=np.int64).reshape(-1, 2)


def _f(vals: list[float]) -> np.ndarray:
    return np.array(vals, dtype=float)


@dataclass
class Scene:
    time_s: float
    ids: list[str]
    speed_mps: np.ndarray  # (N,)
    accel_mps2: np.ndarray  # (N,) SUMO's acceleration over the last step
    lane_ids: list[str]
    lane_index: np.ndarray  # (N,) int
    lane_pos_m: np.ndarray  # (N,) front bumper position along the lane
    length_m: np.ndarray  # (N,)
    xy_m: np.ndarray  # (N, 2) front bumper
    controlled: np.ndarray  # (N,) bool
    pairs: np.ndarray  # (M, 2) int [follower, leader or -1]
    gap_m: np.ndarray  # (M,)
    pair_kind: np.ndarray  # (M,) int8 ObstacleKind
    lat_pairs: np.ndarray  # (K, 2) int [controlled ego, neighbour] on the adjacent lanes
    lat_side: np.ndarray  # (K,) int8 +1 left lane, -1 right lane
    lat_role: np.ndarray  # (K,) int8 +1 leader (ahead), -1 follower (behind)
    lat_gap_m: np.ndarray  # (K,) bumper-to-bumper, longitudinal
    conflicts: np.ndarray  # (C, 2) int [controlled ego, foe] whose junction paths cross
    conflict_ego_dist_m: np.ndarray  # (C,) ego front to the conflict point
    conflict_foe_dist_m: np.ndarray  # (C,) foe front to the conflict point (<0: past it)
    conflict_ego_yields: np.ndarray  # (C,) bool: became a leader -1 obstacle
    context: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    # (M,) bool: the follower overlaps its leader (SUMO reported a negative distance, e.g.
    # during a collision with action "warn"); such rows have gap_m == 0
    overlap: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    # (K,) bool: the lateral neighbour is alongside (negative longitudinal gap); lat_gap_m == 0
    lat_overlap: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    # (N,) SUMO angle in degrees (0 = north, clockwise) for controlled vehicles, NaN otherwise
    heading_deg: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # (N, 2) per side (right, left): the adjacent lane leads on along the route (SUMO's
    # getBestLanes), the gap to its first stationary obstacle (inf: none) and that obstacle's
    # ObstacleKind (-1: none); controlled vehicles on normal lanes only (others: True, inf, -1)
    lat_continues: np.ndarray = field(default_factory=lambda: np.ones((0, 2), dtype=bool))
    lat_obstacle_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    lat_obstacle_kind: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int8))
    # (N,) seconds since the vehicle's last lane change (inf: none seen; controlled only)
    since_lane_change_s: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def n(self) -> int:
        return len(self.ids)

    def index(self) -> dict[str, int]:
        """id -> index (built once per scene; do not mutate ``ids`` afterwards)."""
        got: dict[str, int] | None = self.__dict__.get("_index")
        if got is None:
            got = {v: i for i, v in enumerate(self.ids)}
            self.__dict__["_index"] = got
        return got

    @property
    def controlled_idx(self) -> np.ndarray:
        return np.flatnonzero(self.controlled)


@dataclass
class ObstacleRows:
    """Accumulates rows of ``pairs`` / ``gap_m`` / ``pair_kind``."""

    pairs: list[tuple[int, int]] = field(default_factory=list)
    gaps: list[float] = field(default_factory=list)
    kinds: list[int] = field(default_factory=list)

    def add(self, i: int, j: int, gap: float, kind: ObstacleKind) -> None:
        self.pairs.append((i, j))
        self.gaps.append(gap)
        self.kinds.append(int(kind))

    bulk: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=list)

    bulk_overlap: list[np.ndarray] = field(default_factory=list)

    def extend(self, pairs: np.ndarray, gaps: np.ndarray, kind: ObstacleKind) -> None:
        """Add rows; a negative gap (overlap) is reported as 0 and flagged in ``overlap()``."""
        gaps = np.asarray(gaps, dtype=float)
        over = gaps < 0.0
        self.bulk.append((pairs, np.maximum(gaps, 0.0),
                          np.full(len(gaps), int(kind), dtype=np.int8)))
        self.bulk_overlap.append(over)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if not self.pairs:
            if len(self.bulk) == 1:
                return self.bulk[0]
            if not self.bulk:
                return _i2([]), _f([]), np.zeros(0, dtype=np.int8)
        parts = [*self.bulk, (_i2(self.pairs), _f(self.gaps), np.array(self.kinds, dtype=np.int8))]
        return (np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts]),
                np.concatenate([p[2] for p in parts]))

    def overlap(self) -> np.ndarray:
        """(M,) bool aligned with ``arrays()``: rows whose raw gap was negative."""
        parts = [*self.bulk_overlap, np.zeros(len(self.pairs), dtype=bool)]
        return np.concatenate(parts)


def leader_rows(leads: Sequence[Any], min_gap: np.ndarray, index: dict[str, int],
                rows: ObstacleRows) -> None:
    """Same-lane leaders from the VAR_LEADER subscription (``leads[i]`` = (leader id, distance),
    traci: None); SUMO's distance excludes the follower's minGap, which is added back to get
    the bumper-to-bumper gap."""
    get = index.get
    found = [(i, j, ld[1]) for i, ld in enumerate(leads)
             if ld and (j := get(ld[0])) is not None]
    if not found:
        return
    fol, lead, dist = zip(*found, strict=True)
    f = np.array(fol, dtype=np.int64)
    pairs = np.empty((len(f), 2), dtype=np.int64)
    pairs[:, 0], pairs[:, 1] = f, lead
    rows.extend(pairs, np.array(dist, dtype=float) + min_gap[f], ObstacleKind.VEHICLE)


def tls_rows(sumo: Any, ctrl: list[int], ids: list[str], rows: ObstacleRows,
             lookahead_m: float) -> None:
    """Stop lines of red (r, R) and yellow (y, Y) lights ahead of controlled vehicles.

    (``getNextTLS`` is called directly: libsumo does not decode it as a subscription.)"""
    next_tls = sumo.vehicle.getNextTLS
    for i in ctrl:
        for _tls, _link, dist, state in next_tls(ids[i]):
            if dist > lookahead_m:
                break
            if state in "rRyYuU":
                kind = ObstacleKind.RED_LIGHT if state in "rRuU" else ObstacleKind.YELLOW_LIGHT
                rows.add(i, -1, max(float(dist), 0.0), kind)
                break


def lane_end_rows(ctrl: list[int], ids: list[str], lanes: list[str], pos: np.ndarray,
                  lane_len: np.ndarray, route_index: dict[int, int],
                  routes: dict[str, tuple[str, ...]], lane_next: dict[str, frozenset[str]],
                  rows: ObstacleRows, lookahead_m: float) -> None:
    """End of the current lane when it does not lead to the route's next edge (an ending
    acceleration lane, or a turn lane for another direction): a stationary obstacle.
    ``route_index`` maps a controlled vehicle's scene index to its route index."""
    empty: frozenset[str] = frozenset()
    for i in ctrl:
        lane = lanes[i]
        if lane[0] == ":":
            continue
        route, k = routes[ids[i]], route_index.get(i, -1)
        if 0 <= k < len(route) - 1 and route[k + 1] not in lane_next.get(lane, empty):
            gap = float(lane_len[i]) - float(pos[i])
            if gap < lookahead_m:
                rows.add(i, -1, max(gap, 0.0), ObstacleKind.LANE_END)


# getNeighbors mode bits: 1 = right (else left), 2 = leaders (else followers)
_LAT_QUERIES = ((1, 1, 2), (1, -1, 0), (-1, 1, 3), (-1, -1, 1))  # (side, role, mode)


def lateral_rows(sumo: Any, ctrl: list[int], ids: list[str], min_gap: dict[str, float],
                 index: dict[str, int], lane_index: np.ndarray,
                 n_lanes: np.ndarray) -> tuple[np.ndarray, ...]:
    """Leaders and followers on the left and right lanes of each controlled vehicle.

    SUMO answers nothing for a side without a lane (``getParallelLane`` is null: no opposite
    edges in these networks), so only the sides within ``[0, n_lanes)`` are asked. Rows come
    per vehicle in the order of ``_LAT_QUERIES``."""
    out: list[tuple[int, int, int, int, float]] = []
    add = out.append
    neighbors = raw_libsumo(sumo, "vehicle_getNeighbors") or sumo.vehicle.getNeighbors
    get = index.get
    li, nl = lane_index.tolist(), n_lanes.tolist()
    for i in ctrl:
        vid = ids[i]
        own = min_gap[vid]
        if li[i] + 1 < nl[i]:  # left lane: leaders (mode 2), followers (mode 0)
            for other, dist in neighbors(vid, 2):
                j = get(other)
                if j is not None:
                    add((i, j, 1, 1, dist + own))
            for other, dist in neighbors(vid, 0):
                j = get(other)
                if j is not None:
                    add((i, j, 1, -1, dist + min_gap[other]))
        if li[i] > 0:  # right lane: leaders (mode 3), followers (mode 1)
            for other, dist in neighbors(vid, 3):
                j = get(other)
                if j is not None:
                    add((i, j, -1, 1, dist + own))
            for other, dist in neighbors(vid, 1):
                j = get(other)
                if j is not None:
                    add((i, j, -1, -1, dist + min_gap[other]))
    if not out:
        return (_i2([]), np.zeros(0, dtype=np.int8), np.zeros(0, dtype=np.int8), _f([]),
                np.zeros(0, dtype=bool))
    arr = np.array(out, dtype=float)
    gap = arr[:, 4]
    # a neighbour alongside (overlapping longitudinally) has a negative gap: report 0, flag it
    return (arr[:, :2].astype(np.int64), arr[:, 2].astype(np.int8), arr[:, 3].astype(np.int8),
            np.maximum(gap, 0.0), gap < 0.0)


def raw_libsumo(sumo: Any, name: str) -> Any:
    """libsumo's compiled function ``name`` (e.g. ``"vehicle_getNeighbors"``) without the
    Python wrapper around it (one frame less per call), or None for a TraCI connection."""
    return getattr(getattr(sumo, "_libsumo", None), name, None)

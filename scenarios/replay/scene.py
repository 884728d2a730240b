"""Per-step scenes of a recording: the arrays the risk features read, plus target-lane
neighbours and conflict relations in the shield's conventions (plain arrays: ``scenarios``
does not import the shield).

Leaders: the recorded one (NGSIM Preceding) where the format has it and the vehicle is in
the scene; otherwise the closest other vehicle ahead in the follower's heading frame, within
``lateral_tolerance_m`` sideways and heading within ``max_heading_diff_rad`` (crossing traffic
is not a leader), on the same lane where the map knows both lanes (a car just across the
line is a target-lane neighbour, not a leader). Gaps are bumper to bumper along the
follower's heading. Lanes: a lane index across the road (0 = rightmost) from the map
(same-direction neighbours to the right) or from the recorded lane numbers
(:func:`lane_order`). Target-lane neighbours: the nearest vehicle ahead and behind on each
adjacent lane. Conflicts: vehicles on (or one lanelet before) two lanelets that overlap
without being connected (:class:`~scenarios.replay.lanemap.LaneMap`), with each one's
distance to the zone's entry and until its rear has left it. Every recorded
vehicle is a human (``controlled`` False).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from scenarios.replay.lanemap import LaneMap
from scenarios.replay.table import Trajectories

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
#: Target-lane neighbours and conflict partners are looked for within this distance [m].
NEIGHBOUR_RANGE_M = 100.0


@dataclass(frozen=True)
class ReplayScene:
    """One recorded step; satisfies ``rarl_safe.risk.RiskScene``."""

    step: int
    segment: int
    ids: list[str]
    speed_mps: FloatArray
    accel_mps2: FloatArray
    lane_index: IntArray
    xy_m: FloatArray
    """(N, 2) front bumper."""
    controlled: NDArray[np.bool_]
    pairs: IntArray
    """(M, 2) [follower, leader]."""
    gap_m: FloatArray
    centre_m: FloatArray
    """(N, 2) rectangle centre."""
    heading_rad: FloatArray
    length_m: FloatArray
    width_m: FloatArray
    lane: list[str]
    """(N,) lanelet / lane name ("" unknown)."""
    lane_ids: list[str]
    """(N,) "<cross-section>_<lane index>" (the context features count a lane change when the
    index changes within one cross-section; "road" for recorded lane numbers)."""
    lat_pairs: IntArray
    """(K, 2) [ego, neighbour] on an adjacent lane."""
    lat_side: IntArray
    """(K,) +1 the neighbour is on the left lane, -1 right."""
    lat_role: IntArray
    """(K,) +1 ahead (target-lane leader), -1 behind."""
    lat_gap_m: FloatArray
    lane_change_allowed: NDArray[np.bool_]
    """(N, 2) a lane exists to the right (column 0) / left (column 1)."""
    conflict_pairs: IntArray
    """(C, 2) vehicles whose lanelets overlap ahead."""
    conflict_entry_m: FloatArray
    """(C, 2) front bumper to the zone's entry [m] (<= 0 inside)."""
    conflict_exit_m: FloatArray
    """(C, 2) distance until the rear has left the zone [m]."""
    recorded_leader_absent: int = 0
    """Vehicles whose recorded leader (NGSIM Preceding) is not in this scene (not recorded at
    this step, e.g. outside a partial export): no relation."""
    recorded_leader_behind: int = 0
    """Vehicles whose recorded leader is not ahead along their heading: no relation."""


def leaders(xy_m: FloatArray, heading_rad: FloatArray, length_m: FloatArray,
            width_m: FloatArray, lateral_tolerance_m: float = 0.5,
            max_heading_diff_rad: float = np.pi / 4,
            same_lane: NDArray[np.bool_] | None = None) -> tuple[IntArray, FloatArray]:
    """(M, 2) [follower, leader] and (M,) gaps [m] from centre positions, at most one leader
    per vehicle; ``same_lane[i, j]`` False excludes j as i's leader (another lane)."""
    n = xy_m.shape[0]
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    along, side, turn = _frames(xy_m, heading_rad)
    gap = along - 0.5 * (length_m[:, None] + length_m[None, :])
    ok = ((along > 0.0) & (side < 0.5 * (width_m[:, None] + width_m[None, :])
                           + lateral_tolerance_m) & (turn < max_heading_diff_rad))
    if same_lane is not None:
        ok &= same_lane
    np.fill_diagonal(ok, False)
    cand = np.where(ok, along, np.inf)
    best = np.argmin(cand, axis=1)
    has = np.isfinite(cand[np.arange(n), best])
    follower = np.flatnonzero(has)
    pairs = np.stack([follower, best[has]], axis=1).astype(np.int64)
    return pairs, np.maximum(gap[follower, best[has]], 0.0)


def _frames(xy_m: FloatArray, heading_rad: FloatArray) -> tuple[FloatArray, FloatArray,
                                                                FloatArray]:
    """[i, j]: j's offset along i's heading, |sideways| offset, and heading difference."""
    fwd = np.stack([np.cos(heading_rad), np.sin(heading_rad)], axis=1)
    delta = xy_m[None, :, :] - xy_m[:, None, :]
    along = (delta * fwd[:, None, :]).sum(axis=2)
    side = np.abs(delta[..., 0] * fwd[:, None, 1] - delta[..., 1] * fwd[:, None, 0])
    turn = np.abs((heading_rad[None, :] - heading_rad[:, None] + np.pi) % (2 * np.pi) - np.pi)
    return along, side, turn


def lane_order(names: set[str]) -> dict[str, int]:
    """Lane index (0 = rightmost) of recorded NGSIM lane numbers: 1..9 count from the left
    edge (NGSIM's convention), 11 is a left-turn bay (left of lane 1), 12 a right-turn bay
    (right of the rightmost); other numbers (0 = inside the intersection) get no index."""
    through = sorted(int(n) for n in names if n.isdigit() and 1 <= int(n) <= 9)
    left_to_right = (["11"] if "11" in names else []) + [str(n) for n in through] + (
        ["12"] if "12" in names else [])
    return {name: len(left_to_right) - 1 - k for k, name in enumerate(left_to_right)}


def _recorded_leaders(t: Trajectories, rows: IntArray, along: FloatArray,
                      length_m: FloatArray) -> tuple[IntArray, FloatArray, int, int]:
    """Relations to the recorded leaders, and how many could not be used (absent, behind)."""
    assert t.leader_id is not None
    where = {t.vehicle_id[r]: k for k, r in enumerate(rows.tolist())}
    pairs, gaps = [], []
    absent = behind = 0
    for k, r in enumerate(rows.tolist()):
        if not t.leader_id[r]:
            continue
        j = where.get(t.leader_id[r], -1)
        if j < 0 or j == k:
            absent += 1
        elif along[k, j] <= 0.0:
            behind += 1
        else:
            pairs.append((k, j))
            gaps.append(max(along[k, j] - 0.5 * (length_m[k] + length_m[j]), 0.0))
    return (np.asarray(pairs, dtype=np.int64).reshape(-1, 2), np.asarray(gaps, dtype=float),
            absent, behind)


def _lateral(along: FloatArray, turn: FloatArray, side_of: IntArray, length_m: FloatArray
             ) -> tuple[IntArray, IntArray, IntArray, FloatArray]:
    n = along.shape[0]
    pairs, sides, roles, gaps = [], [], [], []
    gap = np.abs(along) - 0.5 * (length_m[:, None] + length_m[None, :])
    for i in range(n):
        for side in (1, -1):
            for role in (1, -1):
                ok = ((side_of[i] == side) & (turn[i] < np.pi / 4) & (role * along[i] >= 0.0)
                      & (np.abs(along[i]) < NEIGHBOUR_RANGE_M))
                ok[i] = False
                if ok.any():
                    j = int(np.flatnonzero(ok)[np.argmin(np.abs(along[i][ok]))])
                    pairs.append((i, j))
                    sides.append(side)
                    roles.append(role)
                    gaps.append(max(float(gap[i, j]), 0.0))
    return (np.asarray(pairs, dtype=np.int64).reshape(-1, 2), np.asarray(sides, np.int64),
            np.asarray(roles, np.int64), np.asarray(gaps, dtype=float))


def _conflicts(lane_map: LaneMap, lanes: list[str], front: FloatArray, length_m: FloatArray
               ) -> tuple[IntArray, FloatArray, FloatArray]:
    """Per vehicle pair, the first conflict zone ahead of both (own lanelet or a successor)."""
    n = len(lanes)
    ahead: list[dict[str, tuple[float, int]]] = []  # lanelet -> (offset of its start, vehicle)
    for i in range(n):
        places: dict[str, tuple[float, int]] = {}
        if lanes[i]:
            s, _ = lane_map.project(lanes[i], front[i:i + 1])
            places[lanes[i]] = (-float(s[0]), i)
            rest = float(lane_map.arc_m[lanes[i]][-1] - s[0])
            for nxt in lane_map.by_id[lanes[i]].successors:
                if nxt in lane_map.by_id:
                    places[nxt] = (rest, i)
        ahead.append(places)
    pairs: list[tuple[int, int]] = []
    entry: list[tuple[float, float]] = []
    exit_: list[tuple[float, float]] = []
    seen: set[tuple[int, int]] = set()
    for zone in lane_map.zones:
        for i in range(n):
            for j in range(n):
                if i == j or zone.a not in ahead[i] or zone.b not in ahead[j]:
                    continue
                ei = ahead[i][zone.a][0] + zone.a_span_m[0]
                ej = ahead[j][zone.b][0] + zone.b_span_m[0]
                xi = ahead[i][zone.a][0] + zone.a_span_m[1] + length_m[i]
                xj = ahead[j][zone.b][0] + zone.b_span_m[1] + length_m[j]
                if min(xi, xj) <= 0.0 or max(ei, ej) > NEIGHBOUR_RANGE_M:
                    continue  # one has left the zone, or both are far
                key = (min(i, j), max(i, j))
                if key in seen:
                    continue  # one relation per pair: the first zone found
                seen.add(key)
                pairs.append((i, j))
                entry.append((ei, ej))
                exit_.append((xi, xj))
    return (np.asarray(pairs, dtype=np.int64).reshape(-1, 2),
            np.asarray(entry, dtype=float).reshape(-1, 2),
            np.asarray(exit_, dtype=float).reshape(-1, 2))


def _same_lane(lane_map: LaneMap | None, lanes: list[str]) -> NDArray[np.bool_] | None:
    """[i, j]: j may lead i: both on one lane (the same lanelet or within five successors or
    predecessors), or either lane unknown (then geometry alone decides)."""
    if lane_map is None:
        return None
    n = len(lanes)
    out = np.ones((n, n), dtype=bool)
    for i, a in enumerate(lanes):
        for j, b in enumerate(lanes):
            if a and b and a in lane_map.by_id and b in lane_map.by_id:
                out[i, j] = lane_map.same_lane(a, b)
    return out


def replay_scenes(t: Trajectories, lane_map: LaneMap | None = None) -> Iterator[ReplayScene]:
    """The scenes of every recorded step, segment by segment, in time order. Without a map,
    lane names are read as NGSIM lane numbers (:func:`lane_order`)."""
    numbers = lane_order(set(t.lane)) if lane_map is None else {}

    def section(lane: str) -> str:
        if lane_map is None:
            return "road"
        return lane_map.section.get(lane, "none")

    seg = t.segments
    key = seg * (int(t.step.max()) + 2) + t.step
    bounds = np.flatnonzero(np.diff(key)) + 1
    for rows in np.split(np.arange(t.n_rows, dtype=np.int64), bounds):
        heading = t.heading_rad[rows]
        centre = np.stack([t.x_m[rows], t.y_m[rows]], axis=1)
        length, width = t.length_m[rows], t.width_m[rows]
        fwd = np.stack([np.cos(heading), np.sin(heading)], axis=1)
        front = centre + 0.5 * length[:, None] * fwd
        lanes = [t.lane[r] for r in rows.tolist()]
        along, _, turn = _frames(centre, heading)
        absent = behind = 0
        if t.leader_id is not None:
            pairs, gap, absent, behind = _recorded_leaders(t, rows, along, length)
        else:
            pairs, gap = leaders(centre, heading, length, width,
                                 same_lane=_same_lane(lane_map, lanes))
        n = rows.size
        side_of = np.zeros((n, n), dtype=np.int64)
        allowed = np.zeros((n, 2), dtype=bool)
        if lane_map is not None:
            index = np.array([lane_map.lane_index.get(x, 0) for x in lanes], dtype=np.int64)
            for i, a in enumerate(lanes):
                ll = lane_map.by_id.get(a)
                if ll is not None:
                    allowed[i] = (bool(ll.adjacent_right), bool(ll.adjacent_left))
                    for j, b in enumerate(lanes):
                        side_of[i, j] = lane_map.side_of(a, b) if a != b else 0
            cpairs, centry, cexit = _conflicts(lane_map, lanes, front, length)
        else:
            index = np.array([numbers.get(x, 0) for x in lanes], dtype=np.int64)
            known = np.array([x in numbers for x in lanes])
            top = max(numbers.values(), default=0)
            allowed = np.stack([known & (index > 0), known & (index < top)], axis=1)
            diff = index[None, :] - index[:, None]
            both = known[:, None] & known[None, :]
            side_of = np.where(both & (np.abs(diff) == 1), diff, 0).astype(np.int64)
            cpairs, centry, cexit = (np.zeros((0, 2), np.int64), np.zeros((0, 2)),
                                     np.zeros((0, 2)))
        lat_pairs, lat_side, lat_role, lat_gap = _lateral(along, turn, side_of, length)
        first = int(rows[0])
        yield ReplayScene(
            step=int(t.step[first]), segment=int(seg[first]),
            ids=[t.vehicle_id[r] for r in rows.tolist()], speed_mps=t.speed_mps[rows],
            accel_mps2=t.accel_mps2[rows], lane_index=index, xy_m=front,
            controlled=np.zeros(n, dtype=bool), pairs=pairs, gap_m=gap, centre_m=centre,
            heading_rad=heading, length_m=length, width_m=width, lane=lanes,
            lane_ids=[f"{section(x)}_{k}" for x, k in zip(lanes, index.tolist(), strict=True)],
            lat_pairs=lat_pairs,
            lat_side=lat_side, lat_role=lat_role, lat_gap_m=lat_gap,
            lane_change_allowed=allowed, conflict_pairs=cpairs, conflict_entry_m=centry,
            conflict_exit_m=cexit, recorded_leader_absent=absent,
            recorded_leader_behind=behind)

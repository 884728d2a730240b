"""Lane maps of recordings (CommonRoad lanelets, Lanelet2): which lanelet a vehicle is on,
its neighbours' lanelets, a lane index across the road, and the conflict zones where
unconnected lanelets overlap (intersections, merges)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
#: Spacing of the centreline samples used to measure conflict zones along a lanelet [m].
SAMPLE_M = 0.5


@dataclass(frozen=True)
class Lanelet:
    id: str
    left_m: FloatArray
    """(P, 2) left bound, in driving direction."""
    right_m: FloatArray
    """(Q, 2) right bound, in driving direction."""
    successors: tuple[str, ...] = ()
    predecessors: tuple[str, ...] = ()
    adjacent_left: str = ""
    """The lanelet on the left driven in the same direction ("" none)."""
    adjacent_right: str = ""
    kind: str = ""
    """Lanelet type or subtype as the map says (e.g. "highway", "road", "accessRamp")."""

    @property
    def polygon_m(self) -> FloatArray:
        """(P + Q, 2) left bound followed by the reversed right bound."""
        return np.concatenate([self.left_m, self.right_m[::-1]])


def resample(line: FloatArray, count: int) -> FloatArray:
    """(count, 2) points evenly spaced by arc length along a polyline."""
    seg = np.hypot(*np.diff(line, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    at = np.linspace(0.0, s[-1], count)
    return np.stack([np.interp(at, s, line[:, 0]), np.interp(at, s, line[:, 1])], axis=1)


def inside(polygon: FloatArray, xy: FloatArray) -> NDArray[np.bool_]:
    """(S,) even-odd ray-casting test of points (S, 2) against one polygon."""
    x, y = xy[:, 0:1], xy[:, 1:2]
    a, b = polygon, np.roll(polygon, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return np.asarray((crosses & (x < at)).sum(axis=1) % 2 == 1)


@dataclass(frozen=True)
class ConflictZone:
    """Where lanelets ``a`` and ``b`` overlap without being connected: arc-length interval
    [start, end] of each one's centreline inside the other [m]."""

    a: str
    b: str
    a_span_m: tuple[float, float]
    b_span_m: tuple[float, float]


@dataclass
class LaneMap:
    """The lanelets of one map, with derived centrelines, lane indices and conflict zones."""

    lanelets: list[Lanelet]
    by_id: dict[str, Lanelet] = field(init=False)
    centre_m: dict[str, FloatArray] = field(init=False)
    """Centreline samples (about every :data:`SAMPLE_M`) per lanelet."""
    arc_m: dict[str, FloatArray] = field(init=False)
    """Arc length of each centreline sample [m]."""
    lane_index: dict[str, int] = field(init=False)
    """Lanelets to the right of each one in the same direction (0 = rightmost)."""
    section: dict[str, str] = field(init=False)
    """Cross-section of each lanelet: the smallest id among the lanelets it is linked to by
    same-direction neighbours (moving to a successor changes it, a lane change does not)."""
    zones: list[ConflictZone] = field(init=False)

    def __post_init__(self) -> None:
        self.by_id = {ll.id: ll for ll in self.lanelets}
        self.centre_m, self.arc_m = {}, {}
        for ll in self.lanelets:
            length = float(np.hypot(*np.diff(ll.left_m, axis=0).T).sum())
            count = max(int(length / SAMPLE_M) + 1, 2)
            centre = 0.5 * (resample(ll.left_m, count) + resample(ll.right_m, count))
            self.centre_m[ll.id] = centre
            self.arc_m[ll.id] = np.concatenate(
                [[0.0], np.cumsum(np.hypot(*np.diff(centre, axis=0).T))])
        self.lane_index = {}
        for ll in self.lanelets:
            k, seen, cur = 0, {ll.id}, ll.adjacent_right
            while cur and cur in self.by_id and cur not in seen:
                seen.add(cur)
                k += 1
                cur = self.by_id[cur].adjacent_right
            self.lane_index[ll.id] = k
        self.section = {}
        for ll in self.lanelets:
            if ll.id in self.section:
                continue
            group, todo = {ll.id}, [ll.id]
            while todo:
                here = self.by_id[todo.pop()]
                for nb in (here.adjacent_left, here.adjacent_right):
                    if nb and nb in self.by_id and nb not in group:
                        group.add(nb)
                        todo.append(nb)
            name = min(group)
            self.section.update(dict.fromkeys(group, name))
        self.zones = self._conflict_zones()

    def connected(self, a: str, b: str) -> bool:
        """Same lanelet, successor/predecessor or adjacent (no conflict between them)."""
        la, lb = self.by_id[a], self.by_id[b]
        return (a == b or b in la.successors or b in la.predecessors or a in lb.successors
                or a in lb.predecessors or b in (la.adjacent_left, la.adjacent_right)
                or a in (lb.adjacent_left, lb.adjacent_right)
                or bool(set(la.predecessors) & set(lb.predecessors)))  # a fork: not a conflict

    def same_lane(self, a: str, b: str, hops: int = 5) -> bool:
        """``b`` is ``a``, lies within ``hops`` successors or predecessors of it, or shares a
        predecessor or successor with it (the branches of a fork or a merge overlap there)."""
        if a == b:
            return True
        la, lb = self.by_id.get(a), self.by_id.get(b)
        if la is not None and lb is not None and (
                set(la.predecessors) & set(lb.predecessors)
                or set(la.successors) & set(lb.successors)):
            return True
        for step in ("successors", "predecessors"):
            frontier = {a}
            for _ in range(hops):
                frontier = {n for x in frontier if x in self.by_id
                            for n in getattr(self.by_id[x], step)}
                if b in frontier:
                    return True
        return False

    def _conflict_zones(self) -> list[ConflictZone]:
        boxes = {ll.id: (ll.polygon_m.min(axis=0), ll.polygon_m.max(axis=0))
                 for ll in self.lanelets}
        zones = []
        ids = [ll.id for ll in self.lanelets]
        for i, a in enumerate(ids):
            for b in ids[i + 1:]:
                (alo, ahi), (blo, bhi) = boxes[a], boxes[b]
                if (ahi < blo).any() or (bhi < alo).any() or self.connected(a, b):
                    continue
                in_b = inside(self.by_id[b].polygon_m, self.centre_m[a])
                in_a = inside(self.by_id[a].polygon_m, self.centre_m[b])
                if in_b.sum() < 2 or in_a.sum() < 2:
                    continue  # touching corners, not a shared area
                sa, sb = self.arc_m[a][in_b], self.arc_m[b][in_a]
                zones.append(ConflictZone(a, b, (float(sa.min()), float(sa.max())),
                                          (float(sb.min()), float(sb.max()))))
        return zones

    def locate(self, xy_m: FloatArray, heading_rad: FloatArray) -> list[str]:
        """Lanelet of each point: among the lanelets containing it, the one whose direction
        is closest to the heading ("" none)."""
        out = [""] * xy_m.shape[0]
        best = np.full(xy_m.shape[0], np.inf)
        for ll in self.lanelets:
            hit = np.flatnonzero(inside(ll.polygon_m, xy_m))
            if hit.size == 0:
                continue
            _, direction = self.project(ll.id, xy_m[hit])
            turn = np.abs((heading_rad[hit] - direction + np.pi) % (2 * np.pi) - np.pi)
            for k, i in enumerate(hit.tolist()):
                if turn[k] < best[i]:
                    best[i], out[i] = turn[k], ll.id
        return out

    def project(self, lanelet: str, xy_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(S,) arc length along the lanelet's centreline of the nearest sample [m], and the
        centreline's direction there [rad]."""
        centre, arc = self.centre_m[lanelet], self.arc_m[lanelet]
        d = np.hypot(centre[None, :, 0] - xy_m[:, None, 0], centre[None, :, 1] - xy_m[:, None, 1])
        k = np.argmin(d, axis=1)
        nxt = np.minimum(k + 1, centre.shape[0] - 1)
        prv = np.maximum(nxt - 1, 0)
        step = centre[nxt] - centre[prv]
        return arc[k], np.arctan2(step[:, 1], step[:, 0])

    def side_of(self, a: str, b: str) -> int:
        """+1 when ``b`` is the left neighbour of ``a`` (directly, or the neighbour of one of
        its successors/predecessors), -1 right, 0 neither."""
        la = self.by_id.get(a)
        if la is None or b not in self.by_id:
            return 0
        around = [la, *(self.by_id[x] for x in (*la.successors, *la.predecessors)
                        if x in self.by_id)]
        for ll in around:
            if b == ll.adjacent_left:
                return 1
            if b == ll.adjacent_right:
                return -1
        return 0

"""The adjacent (target) lanes of controlled vehicles: route continuation and obstacles.

For lane-change admission the shield needs, per controlled vehicle and side (right, left):

* whether the target lane leads on along the vehicle's route: SUMO's ``vehicle.getBestLanes``
  (``allowsContinuation``; a turn lane for another direction, an ending acceleration lane
  and a sidewalk do not);
* the gap from the vehicle's front to the target lane's first stationary obstacle: its end
  when the route must leave it earlier than the best lanes (``getBestLanes`` continuation
  length, measured from the start of the current edge's lane, shorter than the longest one),
  and the stop line of a red or yellow light on the target lane's link towards the route's
  next lane (the light's state per link, read once per light per step through
  :class:`~scenarios.sumo.junctions.NextLinks`). The stop line is taken at the end of the
  target lane, at the vehicle's own lane position (parallel lanes of an edge share their
  positions up to the junction shape).

``getBestLanes`` is asked once per vehicle and edge (its lanes and continuation lengths follow
from the route and the edge); everything else is dictionary look-ups.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.junctions import NextLinks
from scenarios.sumo.netinfo import NetInfo

NO_OBSTACLE = -1  # kind of a side without a target-lane obstacle
_LANE_END_TOL_M = 1e-3

# lane id -> (continuation length from the lane's start [m], continues the route, next lane)
_Table = dict[str, tuple[float, bool, str]]
# per side of a vehicle's lane: (column, continues, lane-end position [m] or inf, the light
# (id, link index) on the target lane's link towards the route's next lane or None, the
# target lane's length [m])
_Side = tuple[int, bool, float, tuple[str, int] | None, float]


class TargetLanes:
    """Per-vehicle cache of ``getBestLanes`` and the per-step target-lane arrays."""

    def __init__(self, sumo: Any, net: NetInfo, links: NextLinks) -> None:
        self.sumo, self.net, self.links = sumo, net, links
        self._best: dict[str, tuple[str, _Table, float]] = {}
        self._sides: dict[str, tuple[str, list[_Side]]] = {}  # vid -> (lane, its sides)
        # (incoming lane, outgoing lane) -> head internal lane of that connection
        self._via = {(net.path_from[v], net.path_to[v]): v for v in net.link_state
                     if v in net.path_from and v in net.path_to}

    def forget(self, vid: str) -> None:
        self._best.pop(vid, None)
        self._sides.pop(vid, None)

    def _lane_sides(self, vid: str, lane: str, road: str, k: int, n_lanes: int) -> list[_Side]:
        """The static part of a vehicle's target lanes on its current lane (cached per lane:
        it follows from the lane, the route and the network)."""
        got = self._sides.get(vid)
        if got is not None and got[0] == lane:
            return got[1]
        table, longest = self._table(vid, road)
        net = self.net
        sides: list[_Side] = []
        for col, j in ((0, k - 1), (1, k + 1)):
            if not 0 <= j < n_lanes:
                continue
            target = f"{road}_{j}"
            info = table.get(target)
            if info is None:  # SUMO lists every lane of the edge; a missing one is closed
                sides.append((col, False, np.inf, None, 0.0))
                continue
            length, allows, nxt = info
            end = length if length < longest - _LANE_END_TOL_M else np.inf
            via = self._via.get((target, nxt)) if nxt else None
            tl = net.link_tls.get(via) if via is not None else None
            sides.append((col, allows, end, tl, net.lane_length.get(target, 0.0)))
        self._sides[vid] = (lane, sides)
        return sides

    def _table(self, vid: str, road: str) -> tuple[_Table, float]:
        got = self._best.get(vid)
        if got is None or got[0] != road:
            table: _Table = {}
            for lane, length, _occ, _off, allows, nxt in self.sumo.vehicle.getBestLanes(vid):
                table[lane] = (float(length), bool(allows), nxt[1] if len(nxt) > 1 else "")
            longest = max((t[0] for t in table.values()), default=0.0)
            got = self._best[vid] = (road, table, longest)
        return got[1], got[2]

    def collect(self, ctrl: list[int], ids: list[str], lanes: list[str], road_of: list[str],
                codes: np.ndarray, lane_index: np.ndarray, n_lanes: np.ndarray, pos: np.ndarray,
                lookahead_m: float, junction_lookahead_m: float,
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(N, 2) continues, (N, 2) obstacle gap [m] (inf: none within the look-ahead) and
        (N, 2) obstacle kind (``NO_OBSTACLE``: none); column 0 right, 1 left. Vehicles that are
        uncontrolled or inside a junction keep the defaults (continues, no obstacle).
        ``road_of[codes[i]]`` is vehicle ``i``'s edge (the world's lane table)."""
        n = len(ids)
        cont = np.ones((n, 2), dtype=bool)
        gap = np.full((n, 2), np.inf)
        kind = np.full((n, 2), NO_OBSTACLE, dtype=np.int8)
        links = self.links
        li, nl, p_all, code = lane_index.tolist(), n_lanes.tolist(), pos.tolist(), codes.tolist()
        for i in ctrl:
            lane = lanes[i]
            if lane[0] == ":":
                continue
            p = p_all[i]
            for col, allows, end, tl, target_len in self._lane_sides(
                    ids[i], lane, road_of[code[i]], li[i], nl[i]):
                if not allows:
                    cont[i, col] = False
                if end - p < lookahead_m:
                    gap[i, col], kind[i, col] = max(end - p, 0.0), ObstacleKind.LANE_END
                if tl is None:
                    continue
                state = links.tls_state(tl[0])[tl[1]]
                if state in "rRyYuU":
                    d = max(target_len - p, 0.0)
                    if d < junction_lookahead_m and d < gap[i, col]:
                        gap[i, col] = d
                        kind[i, col] = (ObstacleKind.RED_LIGHT if state in "rRuU"
                                        else ObstacleKind.YELLOW_LIGHT)
        return cont, gap, kind

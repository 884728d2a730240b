"""Vehicles that have left a junction with their front but not yet with their rear.

``junction_rows`` knows a vehicle's junction path from its lane: the internal lane it is on,
or the next link of its approach lane. Once the front is on the exit lane, the vehicle has no
path at that junction any more (its lane may approach the next one), yet its rear can still
cover a point where another path crosses: a 12 m truck stopped 6.8 m into ``ring_EN_1`` still
lay across the ring's inner path ``:rE_4_0`` (roundabout-v0, heavy, careless controller,
seed 0, t = 83.3 s), and an AV on that path drove into it with no conflict reported.

A *tail* is a vehicle on a normal lane whose rear is still behind the lane's start
(``pos < length``) and whose last internal lane, remembered from an earlier step, has a path
that leads to that lane. Its front is then ``path length + pos`` along that path (``d0 =
-(path length + pos)``), as if it were still on it. A controlled vehicle whose path crosses
or merges with the tail's path yields when the tail *covers* the point (the same band as
``junction_rows``: front less than ``AT_POINT_M`` before it, rear not past it by the
width-and-angle clearance), with the obstacle at the stop line while the ego is outside the
junction (do not enter) and ``CONFLICT_MARGIN_M`` before the point inside it. A tail only
moves away from the point, so occupancy is the whole rule (no gap test).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.netinfo import NetInfo, _cumlen
from scenarios.sumo.scene import ObstacleRows

if TYPE_CHECKING:
    from scenarios.sumo.junctions import NextLinks


class Tails:
    """Remembers each vehicle's last internal lane; one per world (held by ``NextLinks``)."""

    def __init__(self, net: NetInfo) -> None:
        self.net = net
        self.path_len = np.array([float(_cumlen(net.path_shape[p])[-1]) for p in net.path_ids])
        self.last: dict[str, str] = {}  # vid -> last internal (path) lane it was seen on

    def forget(self, vid: str) -> None:
        self.last.pop(vid, None)

    def find(self, ids: list[str], lanes: list[str], lane_path: np.ndarray, pos: np.ndarray,
             length: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Update the memory; return the tails: vehicle rows, path codes and ``d0``."""
        for i in np.flatnonzero(lane_path >= 0).tolist():
            self.last[ids[i]] = lanes[i]
        out: list[tuple[int, int, float]] = []
        for i in np.flatnonzero((lane_path < 0) & (pos < length)).tolist():
            lid = self.last.get(ids[i])
            if lid is not None and self.net.path_to.get(lid) == lanes[i]:
                c = self.net.path_index[lid]
                out.append((i, c, -(float(self.path_len[c]) + float(pos[i]))))
        if not out:
            return np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros(0)
        arr = np.array(out, dtype=float)
        return arr[:, 0].astype(int), arr[:, 1].astype(int), arr[:, 2]


def tail_rows(links: NextLinks, ids: list[str], lanes: list[str], lane_path: np.ndarray,
              pos: np.ndarray, length: np.ndarray, ego: np.ndarray, code: np.ndarray,
              d0: np.ndarray, rows: ObstacleRows) -> None:
    """Yield obstacles of the controlled vehicles ``ego`` (on paths ``code[ego]``, ``d0[ego]``
    from their starts) for tails covering a point of their paths (module docstring)."""
    from scenarios.sumo.junctions import AT_POINT_M, CONFLICT_MARGIN_M, conflict_clearance

    ti, tc, td0 = links.tails.find(ids, lanes, lane_path, pos, length)
    if ti.size == 0 or ego.size == 0:
        return
    net = links.net
    ce, ct = code[ego][:, None], tc[None, :]
    de = d0[ego][:, None] + net.conf_s_ego[ce, ct]
    df = td0[None, :] + net.conf_s_foe[ce, ct]
    half = 0.5 * (links.widths(ids, ego)[:, None] + links.widths(ids, ti)[None, :])
    clear = conflict_clearance(half, links.conf_sin[ce, ct])
    cover = (~np.isnan(de) & (de >= 0.0) & (ego[:, None] != ti[None, :])
             & (df < AT_POINT_M) & (df + length[ti][None, :] + clear >= 0.0))
    a, b = np.nonzero(cover)
    if a.size == 0:
        return
    e = ego[a]
    gap = np.where(d0[e] > 0.0, d0[e], de[a, b] - CONFLICT_MARGIN_M)
    rows.extend(np.stack([e, np.full(a.size, -1)], axis=1), np.maximum(gap, 0.0),
                ObstacleKind.CONFLICT)

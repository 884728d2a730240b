"""Static per-lane features, looked up once per lane id and then by array indexing.

SUMO's lane ids are ``<edge id>_<index>`` (internal lanes ``:<junction>_<link>_<index>``), so the
road id and lane index of a vehicle follow from its lane id: the bridge does not subscribe to
them. Every lane seen gets a small integer code; per step, one dictionary look-up per vehicle
gives the codes and the columns below are read by fancy indexing.
"""

from __future__ import annotations

import numpy as np

from scenarios.sumo.netinfo import NetInfo

DEFAULT_SPEED_MPS = 13.89


class LaneTable:
    """Per lane: road (edge) id, index on the edge, lanes on the edge, length, speed limit,
    junction path code (``NetInfo.path_index``, -1 for a lane off the junctions), whether a
    junction path starts at its end (an approach lane), inside a junction (``:``)."""

    def __init__(self, net: NetInfo) -> None:
        self.net = net
        self.code: dict[str, int] = {}
        self.road: list[str] = []
        self._approach = frozenset(net.path_from.values())
        self._cols: list[list[float]] = [[] for _ in range(7)]
        self._arr = np.zeros((7, 0))
        self.index = self.n_lanes = self.path = np.zeros(0, dtype=np.int64)
        self.length = self.speed = np.zeros(0)
        self.approach = self.internal = np.zeros(0, dtype=bool)

    def _add(self, lane: str) -> int:
        k = len(self.road)
        self.code[lane] = k
        road, _, idx = lane.rpartition("_")
        net = self.net
        row = (float(idx), float(net.edge_lanes.get(road, 1)), net.lane_length.get(lane, 0.0),
               net.lane_speed_mps.get(lane, DEFAULT_SPEED_MPS),
               float(net.path_index.get(lane, -1)), float(lane in self._approach),
               float(lane.startswith(":")))
        self.road.append(road)
        for col, v in zip(self._cols, row, strict=True):
            col.append(v)
        arr = np.array(self._cols, dtype=float)
        self._arr = arr
        self.index, self.n_lanes = arr[0].astype(np.int64), arr[1].astype(np.int64)
        self.length, self.speed = arr[2], arr[3]
        self.path = arr[4].astype(np.int64)
        self.approach, self.internal = arr[5] > 0.5, arr[6] > 0.5
        return k

    def codes(self, lanes: list[str]) -> np.ndarray:
        """(N,) lane codes of the given lane ids (new lanes are added)."""
        get = self.code.get
        out = [get(ln) for ln in lanes]
        if None in out:
            out = [self.code[ln] if ln in self.code else self._add(ln) for ln in lanes]
        return np.array(out, dtype=np.int64)


def scene_lanes(scene: object) -> tuple[LaneTable, np.ndarray] | None:
    """The lane table and (N,) lane codes a world attached to its scene, if any."""
    d = getattr(scene, "__dict__", {})
    tab, codes = d.get("_lane_table"), d.get("_lane_codes")
    if tab is None or codes is None:
        return None
    return tab, codes

"""Context labels derived from recorded motion, to score the recogniser on real data.

The SUMO labels (``scenarios.sumo.context.label_contexts``) need the simulator's ground
truth; a recording only has motion and lanes. The rules below mirror them where the
recording can say (the most specific rule wins):

- **lane change**: within 2 s after the vehicle's lane became an adjacent one (map
  neighbours, or recorded lane numbers one apart);
- **on-ramp merge** (highways only): on a merge lane: a lanelet with a same-direction left
  neighbour whose predecessor has none (a ramp joining the road), or that predecessor;
  NGSIM freeway lanes 6 (auxiliary) and 7 (on-ramp). On urban maps the same shape is a turn
  bay opening, not a ramp, so no merge is derived there;
- **stop**: speed below 0.5 m/s with no vehicle leader within 10 m, on an urban road:
  labelled "stopped at a red light" (first in the queue at a signalised stop line; the
  recordings carry no signal states, so this is a proxy). A stop behind a close leader is
  car following, as in SUMO;
- **car following**: a vehicle leader within 5 m + 3 s x speed (SUMO's rule);
- otherwise **free flow**.

Yielding at a junction, roundabout entry and pedestrian crossing cannot be told from the
shipped recordings (no right-of-way, roundabout or pedestrian data) and are never derived.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.context_features import CONTEXT_NAMES
from scenarios.replay import LaneMap, ReplayScene

FREE, FOLLOW, LANE_CHANGE, MERGE = 0, 1, 2, 3
STOPPED_RED = CONTEXT_NAMES.index("stopped_at_red_light")
LANE_CHANGE_WINDOW_S = 2.0
FOLLOW_GAP_S = 3.0
STOP_SPEED_MPS = 0.5
STOP_CLEAR_M = 10.0
NGSIM_MERGE_LANES = ("6", "7")


def merge_lanelets(lane_map: LaneMap | None) -> set[str]:
    """Lanelets of a ramp joining the road (see the module docstring)."""
    if lane_map is None:
        return set()
    out: set[str] = set()
    for ll in lane_map.lanelets:
        if not ll.adjacent_left:
            continue
        for p in ll.predecessors:
            pred = lane_map.by_id.get(p)
            if pred is not None and not pred.adjacent_left:
                out.update((ll.id, p))
    return out


class MotionLabeller:
    """Derives one label per vehicle and step; keeps each vehicle's last lane change."""

    def __init__(self, dt_s: float, lane_map: LaneMap | None, urban: bool,
                 freeway_lane_numbers: bool, highway: bool) -> None:
        self.dt_s = dt_s
        self.lane_map = lane_map
        self.urban = urban
        self.merge = merge_lanelets(lane_map) if highway else set()
        self.ngsim_merge = freeway_lane_numbers
        self.last_lane: dict[str, tuple[str, int]] = {}
        self.since_change_s: dict[str, float] = {}

    def _changed(self, before: tuple[str, int], lane: str, index: int) -> bool:
        if not lane or not before[0] or lane == before[0]:
            return False
        if self.lane_map is not None:
            return self.lane_map.side_of(before[0], lane) != 0
        return abs(index - before[1]) == 1

    def update(self, scene: ReplayScene) -> NDArray[np.int64]:
        """(N,) context index (order of ``CONTEXT_NAMES``) of every vehicle."""
        n = len(scene.ids)
        labels = np.full(n, FREE, dtype=np.int64)
        leader_gap = np.full(n, np.inf)
        if scene.pairs.size:
            np.minimum.at(leader_gap, scene.pairs[:, 0], scene.gap_m)
        speed = np.asarray(scene.speed_mps)
        labels[leader_gap < 5.0 + FOLLOW_GAP_S * speed] = FOLLOW
        for i, vid in enumerate(scene.ids):
            lane, index = scene.lane[i], int(scene.lane_index[i])
            before = self.last_lane.get(vid)
            since = self.since_change_s.get(vid, np.inf) + self.dt_s
            if before is not None and self._changed(before, lane, index):
                since = 0.0
            self.since_change_s[vid] = since
            if lane:
                self.last_lane[vid] = (lane, index)
            if since < LANE_CHANGE_WINDOW_S:
                labels[i] = LANE_CHANGE
            if lane in self.merge or (self.ngsim_merge and lane in NGSIM_MERGE_LANES):
                labels[i] = MERGE
            if self.urban and speed[i] < STOP_SPEED_MPS and leader_gap[i] > STOP_CLEAR_M:
                labels[i] = STOPPED_RED
        return labels

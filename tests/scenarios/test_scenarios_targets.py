"""Target-lane arrays of the scene (route continuation, obstacles, time since a lane change)
against direct SUMO queries on real rollouts."""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.sumo import World
from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.reference import idm_accel
from scenarios.sumo.targets import NO_OBSTACLE

pytest.importorskip("libsumo")


def _direct(w: World, i: int, col: int) -> tuple[bool, float, int] | None:
    """(continues, obstacle gap, kind) of vehicle i's target lane, from fresh SUMO queries."""
    sc = w.scene
    assert sc is not None
    veh, vid = w.sumo.vehicle, sc.ids[i]
    lane = veh.getLaneID(vid)
    if lane.startswith(":"):
        return None
    road, k = veh.getRoadID(vid), veh.getLaneIndex(vid)
    j = k + (1 if col else -1)
    if not 0 <= j < w.sumo.edge.getLaneNumber(road):
        return None
    best = {b[0]: b for b in veh.getBestLanes(vid)}
    target = f"{road}_{j}"
    length, allows, nxt = best[target][1], best[target][4], best[target][5]
    pos = veh.getLanePosition(vid)
    gap, kind = np.inf, NO_OBSTACLE
    if length < max(b[1] for b in best.values()) - 1e-3 and length - pos < w.leader_lookahead_m:
        gap, kind = max(length - pos, 0.0), int(ObstacleKind.LANE_END)
    if len(nxt) > 1:
        for link in w.sumo.lane.getLinks(target):
            if link[0] != nxt[1]:
                continue
            for tls in w.net.tls_ids:
                for idx, group in enumerate(w.sumo.trafficlight.getControlledLinks(tls)):
                    if any(c[0] == target and c[1] == nxt[1] for c in group):
                        state = w.sumo.trafficlight.getRedYellowGreenState(tls)[idx]
                        d = max(w.sumo.lane.getLength(target) - pos, 0.0)
                        if state in "rRyYuU" and d < w.junction_lookahead_m and d < gap:
                            gap = d
                            kind = int(ObstacleKind.RED_LIGHT if state in "rRuU"
                                       else ObstacleKind.YELLOW_LIGHT)
    return bool(allows), float(gap), kind


@pytest.mark.parametrize("sid", ["highway-merge-v0", "intersection-v0"])
def test_target_lanes_match_direct_sumo_queries(sid: str) -> None:
    rng = np.random.default_rng(5)
    seen: dict[str, int] = {"not_continuing": 0, "lane_end": 0, "light": 0, "since": 0}
    with World(sid, np.random.default_rng(6), demand="heavy", av_share=0.5, duration_s=200,
               collision_action="remove") as w:
        sc = w.start()
        while w.time_s < 60.0:
            lc = np.where(sc.controlled & (rng.random(sc.n) < 0.03), rng.choice([-1, 1], sc.n), 0)
            sc = w.step(idm_accel(sc, 25.0 if "highway" in sid else 13.0), lc)
            assert sc.lat_continues.shape == sc.lat_obstacle_m.shape == (sc.n, 2)
            for i in range(sc.n):
                for col in (0, 1):
                    want = _direct(w, i, col) if sc.controlled[i] else None
                    got = (bool(sc.lat_continues[i, col]), float(sc.lat_obstacle_m[i, col]),
                           int(sc.lat_obstacle_kind[i, col]))
                    if want is None:
                        assert got == (True, np.inf, NO_OBSTACLE)
                        continue
                    assert got[0] == want[0] and got[2] == want[2], (sc.ids[i], col, got, want)
                    assert got[1] == pytest.approx(want[1], abs=1e-6)
                    seen["not_continuing"] += not got[0]
                    seen["lane_end"] += got[2] == ObstacleKind.LANE_END
                    seen["light"] += got[2] in (ObstacleKind.RED_LIGHT, ObstacleKind.YELLOW_LIGHT)
            seen["since"] += int(np.count_nonzero(sc.since_lane_change_s < 1.0))
    assert seen["not_continuing"] and seen["lane_end"] and seen["since"]
    if sid == "intersection-v0":
        assert seen["light"], "a red light on a target lane must occur at the intersection"

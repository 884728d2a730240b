"""The scene's shortcuts against SUMO's own answers on real rollouts.

The bridge derives road ids and lane indices from lane ids, asks ``getNeighbors`` only for sides
that have a lane, caches each vehicle's next junction link per lane (priority of signalised
links from the light's state) and asks ``getNextTLS`` only in networks with lights. Here every
step is checked against direct SUMO queries (what the bridge did before).
"""

from __future__ import annotations

import numpy as np
import pytest

from scenarios.sumo import World
from scenarios.sumo.reference import idm_accel

pytest.importorskip("libsumo")

MODES = ((1, 1, 2), (1, -1, 0), (-1, 1, 3), (-1, -1, 1))  # (side, role, getNeighbors mode)


def direct_lateral(w: World) -> list[tuple[int, int, int, int, float]]:
    sc = w.scene
    assert sc is not None
    veh, index = w.sumo.vehicle, sc.index()
    out = []
    for i in sc.controlled_idx.tolist():
        vid = sc.ids[i]
        for s, r, mode in MODES:
            for other, dist in veh.getNeighbors(vid, mode):
                if other in index:
                    mg = veh.getMinGap(vid if r == 1 else other)
                    out.append((i, index[other], s, r, max(float(dist) + mg, 0.0)))
    return out


@pytest.mark.parametrize(("sid", "demand"), [("highway-merge-v0", "heavy"),
                                             ("intersection-v0", "heavy"),
                                             ("roundabout-v0", "heavy")])
def test_scene_matches_direct_sumo_queries(sid: str, demand: str) -> None:
    rng = np.random.default_rng(3)
    n_links = n_lat = 0
    with World(sid, np.random.default_rng(4), demand=demand, av_share=0.5, duration_s=200,
               collision_action="remove") as w:
        sc = w.start()
        veh = w.sumo.vehicle
        while w.time_s < 60.0:
            lc = np.where(sc.controlled & (rng.random(sc.n) < 0.05),
                          rng.choice([-1, 1], sc.n), 0)
            sc = w.step(idm_accel(sc, 25.0 if "highway" in sid else 13.0), lc)
            assert sc.lane_index.tolist() == [veh.getLaneIndex(v) for v in sc.ids]
            assert sc.lane_ids == [veh.getLaneID(v) for v in sc.ids]
            # lateral neighbours: same rows, same gaps
            got = sorted(zip(sc.lat_pairs[:, 0].tolist(), sc.lat_pairs[:, 1].tolist(),
                             sc.lat_side.tolist(), sc.lat_role.tolist(),
                             sc.lat_gap_m.tolist(), strict=True))
            want = sorted(direct_lateral(w))
            assert [g[:4] for g in got] == [x[:4] for x in want]
            assert np.allclose([g[4] for g in got], [x[4] for x in want], atol=1e-6, rtol=0)
            n_lat += len(got)
            # cached next links: same path and priority as a fresh getNextLinks
            links = w._links
            assert links is not None
            for vid, (lane, _code, _prio, _via) in list(links._cache.items()):
                if vid not in sc.index() or veh.getLaneID(vid) != lane:
                    continue
                fresh = veh.getNextLinks(vid)
                want_code = w.net.path_index.get(fresh[0][4], -1) if fresh else -1
                assert links.get(vid, lane) == (want_code, bool(fresh[0][1]) if fresh else
                                                links.get(vid, lane)[1])
                n_links += 1
            if not w.net.tls_ids:
                assert all(not veh.getNextTLS(sc.ids[i]) for i in sc.controlled_idx.tolist())
    assert n_lat > 100
    if sid != "highway-merge-v0":
        assert n_links > 100

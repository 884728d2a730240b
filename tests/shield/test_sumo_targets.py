"""The adapter's new inputs in SUMO: target-lane continuation and obstacles, comfort relations."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("libsumo")

from rarl_safe.shield import LaneChangeReason, Reason, Shield
from rarl_safe.shielded_sumo.adapter import SceneAdapter
from rarl_safe.shielded_sumo.closed_loop import aggressive_proposal, road_allows, shield_config_for
from rarl_safe.shielded_sumo.platoon import proxy_risk
from scenarios.sumo import World


@pytest.mark.parametrize("sid", ["highway-merge-v0", "intersection-v0"])
def test_adapter_passes_targets_and_comfort_relations(sid: str) -> None:
    rng = np.random.default_rng(2)
    seen = {"route": 0, "comfort": 0, "admitted": 0}
    with World(sid, np.random.default_rng(2), demand="heavy", av_share=0.4, duration_s=200,
               collision_action="remove", junction_lookahead_m=80.0) as world:
        cfg = shield_config_for(world)
        shield = Shield(cfg)
        adapter = SceneAdapter(world.spec.net_file)
        sc = world.start()
        while world.time_s < 60.0:
            accel, lc = aggressive_proposal(rng, sc, cfg, lane_change_rate=0.2)
            scene = adapter(sc)
            np.testing.assert_array_equal(scene.lateral.continues, sc.lat_continues)
            np.testing.assert_array_equal(scene.lateral.obstacle_m, sc.lat_obstacle_m)
            # comfort relations: human follower, controlled leader within 3 s of its change
            f, lead = sc.pairs[:, 0], sc.pairs[:, 1]
            recent = sc.controlled & (sc.since_lane_change_s < cfg.lane_change_duration_s)
            want = (lead >= 0) & ~sc.controlled[f] & recent[np.maximum(lead, 0)]
            np.testing.assert_array_equal(scene.comfort, want)
            lc = np.where(road_allows(scene.lateral.allowed, lc), lc, 0)
            out = shield.filter(scene, accel_mps2=accel, risk=proxy_risk(scene), lane_change=lc)
            cols = np.where(lc > 0, 1, 0)
            blocked = (lc != 0) & ~sc.lat_continues[np.arange(sc.n), cols]
            assert np.all(out.lane_change[blocked] == 0)
            assert np.all(out.lane_change_reason[blocked] == LaneChangeReason.ROUTE)
            seen["route"] += int(blocked.sum())
            seen["admitted"] += int(np.count_nonzero(out.lane_change))
            if out.comfort is not None:
                seen["comfort"] += 1
                bound = out.comfort_bound_mps2
                kept = ~np.isfinite(bound) | (out.accel_mps2 >= bound - 1e-9)
                assert np.all(kept | (out.reason == Reason.COMFORT_OVERRIDDEN) | out.fallback)
            sc = world.step(out.accel_mps2, out.lane_change)
    assert seen["route"] and seen["admitted"] and seen["comfort"], seen

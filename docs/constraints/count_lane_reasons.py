"""Count lane-change decisions and comfort interventions of the shield in SUMO closed loop.

Run from the repository root (about 40 s):

    .venv/bin/python docs/constraints/count_lane_reasons.py

The proposals, world and shield are those of ``rarl_safe.shielded_sumo.closed_loop.run_closed_loop``
(120 s, medium demand, av_share 0.3, seed 0, collision action ``remove``); per scenario it
prints the lane-change reasons, the relation-steps with a comfort relation, the vehicle-steps
raised by a comfort bound or overriding one, and SUMO's collision counts. The table of
docs/shield_sumo.md (*Target lanes and comfort relations*) is this output.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from rarl_safe.shield import LaneChangeReason, Reason, Shield
from rarl_safe.shielded_sumo.adapter import SceneAdapter
from rarl_safe.shielded_sumo.closed_loop import aggressive_proposal, road_allows, shield_config_for
from rarl_safe.shielded_sumo.platoon import proxy_risk
from scenarios.sumo import World


def count(scenario: str, seed: int = 0, duration_s: float = 120.0) -> Counter[str]:
    rng = np.random.default_rng(seed)
    out_counts: Counter[str] = Counter()
    with World(scenario, rng, demand="medium", av_share=0.3, duration_s=duration_s + 60.0,
               collision_action="remove", junction_lookahead_m=80.0) as world:
        cfg = shield_config_for(world)
        shield, adapter = Shield(cfg), SceneAdapter(world.spec.net_file)
        sc = world.start()
        while world.time_s < duration_s - 1e-9:
            accel, lc = aggressive_proposal(rng, sc, cfg)
            scene = adapter(sc)
            lc = np.where(road_allows(scene.lateral.allowed, lc), lc, 0)
            out = shield.filter(scene, accel_mps2=accel, risk=proxy_risk(scene), lane_change=lc)
            for i in np.flatnonzero(lc):
                out_counts[LaneChangeReason(int(out.lane_change_reason[i])).name.lower()] += 1
            out_counts["comfort_relation_steps"] += int(scene.comfort.sum())
            out_counts["raised_by_comfort"] += int(np.sum(out.reason == Reason.COMFORT))
            out_counts["comfort_overridden"] += int(np.sum(out.reason == Reason.COMFORT_OVERRIDDEN))
            sc = world.step(out.accel_mps2, out.lane_change)
        out_counts.update({f"collisions_{k}": v for k, v in world.collisions.counts().items()})
    return out_counts


if __name__ == "__main__":
    for sid in ("highway-merge-v0", "intersection-v0", "roundabout-v0"):
        print(sid, dict(sorted(count(sid).items())))

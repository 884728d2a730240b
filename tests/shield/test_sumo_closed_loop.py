"""Closed loop in SUMO: careless controlled vehicles behind the shield (issue 5, part 4).

Every family at medium demand: controlled vehicles propose mostly full throttle, random
accelerations and random lane changes; with the shield no collision has a controlled vehicle
at fault (docs/shield_sumo.md defines it), and the same proposals without the shield collide.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("libsumo")

from rarl_safe.shielded_sumo.adapter import SceneAdapter
from rarl_safe.shielded_sumo.closed_loop import run_closed_loop
from scenarios.sumo import World
from scenarios.sumo.reference import idm_accel

FAMILIES = ("highway-merge-v0", "intersection-v0", "roundabout-v0")
SHORT_S = 120.0


def _explain(result: dict[str, object]) -> str:
    return "; ".join(str(v) for v in result["at_fault_events"])  # type: ignore[attr-defined]


@pytest.mark.parametrize("scenario", FAMILIES)
def test_shielded_vehicles_are_never_at_fault(scenario: str) -> None:
    res = run_closed_loop(scenario, np.random.default_rng(0), shielded=True, duration_s=SHORT_S)
    assert res["controlled_steps"] > 3000, "too few controlled vehicle steps to mean anything"
    assert res["accel_interventions"] > 0 and res["lane_changes_refused"] > 0
    assert res["fallbacks"] == 0
    assert res["at_fault"] == 0, _explain(res)


@pytest.mark.parametrize("scenario", FAMILIES)
def test_without_the_shield_the_same_proposals_collide(scenario: str) -> None:
    res = run_closed_loop(scenario, np.random.default_rng(0), shielded=False, duration_s=SHORT_S)
    assert res["at_fault"] > 0


def test_adapter_matches_the_bridge_scene() -> None:
    with World(
        "intersection-v0", np.random.default_rng(3), demand="medium", av_share=0.5, duration_s=120.0
    ) as world:
        sc = world.start()
        adapter = SceneAdapter(world.spec.net_file)
        seen_conflicts = seen_lateral = False
        while world.time_s < 60.0:
            scene = adapter(sc)
            assert scene.n_vehicles == sc.n and scene.vehicle_ids == tuple(sc.ids)
            np.testing.assert_array_equal(scene.pairs, sc.pairs)
            np.testing.assert_array_equal(scene.gap_m, sc.gap_m)
            allowed = scene.lateral.allowed
            assert not allowed[~sc.controlled].any()
            internal = np.array([ln.startswith(":") for ln in sc.lane_ids], dtype=bool)
            assert not allowed[internal].any()
            # lane index 1 is the rightmost car lane (0 is the sidewalk): never to the right
            on_first = (sc.lane_index == 1) & ~internal
            assert not allowed[on_first, 0].any()
            cr = scene.conflicts
            if cr.size:
                seen_conflicts = True
                assert (cr.exit_m >= cr.entry_m).all()
                key = {(int(a), int(b)) for a, b in cr.pairs}
                assert not any((b, a) in key for a, b in key), "AV pairs appear once"
            seen_lateral |= bool(scene.lateral.pairs.size)
            sc = world.step(idm_accel(sc, 13.0))
        assert seen_conflicts and seen_lateral


SLOW = [(sid, seed) for sid in FAMILIES for seed in range(4)]


@pytest.mark.slow
@pytest.mark.parametrize(("scenario", "seed"), SLOW)
def test_long_runs_are_never_at_fault(scenario: str, seed: int) -> None:
    res = run_closed_loop(scenario, np.random.default_rng(seed), shielded=True, duration_s=300.0)
    assert res["at_fault"] == 0, _explain(res)

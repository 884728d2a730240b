"""Shielded runs that once had a controlled vehicle at fault (benchmarks/shield_controllers.py).

roundabout-v0, heavy, ``careless``, seed 0, 1200 steps: the AV ``N_in.14`` entered the ring at
t = 88.5 s after the bridge's entry yield obstacle appeared inside its stopping distance (fixed
by ``scenarios/sumo/yield_gate.py``); with that fixed, the AV ``S_in.8`` hit the rear of a
truck still lying across its ring path at t = 83.3 s (fixed by
``scenarios/sumo/junction_tails.py``). About 10 s.

intersection-v0, heavy, ``careless``, seed 0, 1200 steps: the turning AV ``W2C.16`` hit the
pedestrian ``p.19`` on the crossing ``:C_22_0`` at t = 111.2 s; the person had stepped on from
the walking area 0.5 m ahead of it, inside its stopping distance (fixed by counting people
about to step on: ``scenarios/sumo/pedestrians.py``). About 15 s.
"""

from __future__ import annotations

import pytest

from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield


@pytest.mark.slow
def test_roundabout_heavy_careless_seed0_has_no_at_fault_collision() -> None:
    got = run_shield(ShieldRunConfig(scenario="roundabout-v0", controller="careless",
                                     demand="heavy", steps=1200, seed=0))
    assert got["controlled_vehicle_steps"] > 10_000
    assert got["at_fault_events"] == []
    assert got["collisions_at_fault"] == 0


@pytest.mark.slow
def test_intersection_heavy_careless_seed0_has_no_at_fault_pedestrian_collision() -> None:
    got = run_shield(ShieldRunConfig(scenario="intersection-v0", controller="careless",
                                     demand="heavy", steps=1200, seed=0))
    assert got["controlled_vehicle_steps"] > 5_000
    assert got["at_fault_events"] == []
    assert got["collisions_at_fault"] == 0

"""A shorter soak behind ``slow`` (the hour-long one is benchmarks/shield_soak.py): 20
simulated minutes of the heavy highway merge, ``idm`` behind the shield, through the runner of
``rarl-safe shield``. It must keep moving (no deadlock, no vehicle standing for a minute,
outflow in every window after the first), cause no at-fault collision and not grow in memory.
Several minutes of CPU. It found the side contact of t = 415.0 s (``hw_in.389`` changed back
into ``hw_acc_1`` in the step that the human ``ramp.76`` changed into it from ``hw_acc_0``),
fixed by lane-change mode 256 (scenarios/sumo/world.py)."""

from __future__ import annotations

import pytest

pytest.importorskip("libsumo")

from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield


@pytest.mark.slow
def test_twenty_minutes_of_heavy_merge_traffic_keep_moving_and_stay_safe() -> None:
    got = run_shield(ShieldRunConfig(scenario="highway-merge-v0", controller="idm",
                                     demand="heavy", steps=12_000, seed=31337))
    assert got["collisions_at_fault"] == 0, got["at_fault_events"]
    assert got["deadlock_s"] == 0.0 and got["deadlocks"] == []
    windows = got["windows"]
    assert len(windows) == 4
    assert all(w["outflow_veh_per_h"] > 0 for w in windows[1:])
    assert all(w["mean_speed_mps"] > 1.0 for w in windows)
    assert windows[-1]["rss_mb"] - windows[0]["rss_mb"] < 50.0

"""The SUMO closed loop with readings delayed and perturbed at the sensing bounds: the runner
of ``rarl-safe shield`` routes the shield through the delay compensator (short run)."""

from __future__ import annotations

from pathlib import Path

from rarl_safe.shield.config import SensingBounds
from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield
from rarl_safe.shielded_sumo.sensing import SensingNoise


def test_intersection_at_the_bounds_has_no_at_fault_collision() -> None:
    b = SensingBounds()
    noise = SensingNoise(b.max_delay_s, b.human_max_delay_s, b.gap_error_m, b.speed_error_mps)
    cfg = ShieldRunConfig(scenario="intersection-v0", controller="careless", demand="medium",
                          steps=300, seed=1, sensing=noise)
    got = run_shield(cfg)
    assert got["collisions_at_fault"] == 0
    assert got["controlled_vehicle_steps"] > 0
    assert got["intervention_rate"] > 0.0
    assert got["config"]["sensing"]["human_delay_s"] == b.human_max_delay_s
    # Lane changes are not admitted on compensated readings.
    assert got["lane_changes_refused"] == got["lane_changes_proposed"]


def test_shield_command_sensing_options(tmp_path: Path) -> None:
    import json

    from rarl_safe.cli import main

    out = tmp_path / "run"
    assert main(["shield", "--scenario", "roundabout-v0", "--controller", "idm", "--steps",
                 "100", "--sensing-human-delay-s", "0.2", "--sensing-gap-error-m", "0.3",
                 "--ignore-sensing", "--out", str(out)]) == 0
    doc = json.loads((out / "summary.json").read_text())
    assert doc["config"]["sensing"]["human_delay_s"] == 0.2
    assert doc["config"]["sensing"]["gap_error_m"] == 0.3
    assert doc["config"]["shield_sensing"]["compensate"] is False

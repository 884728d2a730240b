"""``rarl-safe shield`` end to end: every family, a user callable, bad controllers."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("libsumo")

from rarl_safe.cli import main
from rarl_safe.controllers import ControllerError, check_proposal, make_controller
from rarl_safe.shield import ShieldConfig
from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield
from scenarios.sumo.scene import Scene as BridgeScene

KEYS = ("collisions_total", "collisions_at_fault", "throughput_veh_per_h", "intervention_rate",
        "fallback_steps", "steps")
FAMILIES = ("highway-merge-v0", "intersection-v0", "roundabout-v0")
STEPS = 400


# user controllers, imported by the runner as tests.test_shield_command:<name>
def full_throttle(scene: BridgeScene, rng: np.random.Generator) -> np.ndarray:
    """Every controlled vehicle at 3 m/s², no lane change (accel only)."""
    return np.full(scene.n, 3.0)


def weave(scene: BridgeScene, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Full throttle and a random lane change now and then (accel, lane_change)."""
    lc = np.where(rng.random(scene.n) < 0.05, rng.choice([-1, 1], scene.n), 0)
    return np.full(scene.n, 3.0), lc


def wrong_shape(scene: BridgeScene, rng: np.random.Generator) -> np.ndarray:
    return np.zeros(scene.n + 1)


def not_a_number(scene: BridgeScene, rng: np.random.Generator) -> np.ndarray:
    return np.full(scene.n, np.nan)


def bad_lane(scene: BridgeScene, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros(scene.n), np.full(scene.n, 2)


NOT_CALLABLE = 3


def _summary(out: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return data


@pytest.mark.parametrize("scenario", FAMILIES)
def test_every_family_shielded_never_at_fault(scenario: str, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code = main(["shield", "--scenario", scenario, "--demand", "heavy", "--controller",
                 "careless", "--steps", str(STEPS), "--seed", "1", "--no-shield",
                 "--out", str(out)])
    assert code == 0
    doc = _summary(out)
    for key in KEYS:
        assert key in doc and key in doc["unshielded"]
    assert doc["steps"] == STEPS and doc["config"]["shielded"] is True
    assert doc["unshielded"]["config"]["shielded"] is False
    assert doc["controlled_vehicle_steps"] > 600
    assert doc["collisions_at_fault"] == 0, doc["collisions"]
    assert doc["fallback_steps"] == 0
    assert doc["intervention_rate"] > 0.1
    # the same careless proposals without the shield do collide
    assert doc["unshielded"]["collisions_at_fault"] > 0
    assert doc["unshielded"]["intervention_rate"] == 0.0
    with (out / "steps.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == STEPS and int(rows[-1]["collisions_at_fault"]) == 0
    with (out / "summary.csv").open() as fh:
        runs = [r["run"] for r in csv.DictReader(fh)]
    assert runs == ["shielded", "unshielded"]
    printed = capsys.readouterr().out
    assert "controlled vehicle at fault" in printed and "unshielded" in printed


@pytest.mark.parametrize("controller", ["sumo", "idm", "random"])
def test_builtin_controllers_behind_the_shield(controller: str) -> None:
    res = run_shield(ShieldRunConfig(scenario="highway-merge-v0", controller=controller,
                                     demand="heavy", steps=300, seed=2))
    assert res["controlled_vehicle_steps"] > 300
    assert res["collisions_at_fault"] == 0, res["at_fault_events"]
    assert res["mean_speed_mps"] > 5.0
    assert "unshielded" not in res


def test_user_callable(tmp_path: Path) -> None:
    out = tmp_path / "user"
    assert main(["shield", "--scenario", "roundabout-v0", "--controller",
                 "tests.test_shield_command:weave", "--steps", "300", "--out", str(out)]) == 0
    doc = _summary(out)
    assert doc["config"]["controller"] == "tests.test_shield_command:weave"
    assert doc["collisions_at_fault"] == 0 and doc["intervention_rate"] > 0.0
    assert doc["lane_changes_proposed"] > 0
    assert "unshielded" not in doc
    res = run_shield(ShieldRunConfig(scenario="intersection-v0", steps=250, demand="heavy",
                                     controller="tests.test_shield_command:full_throttle"))
    assert res["collisions_at_fault"] == 0 and res["lane_changes_proposed"] == 0


@pytest.mark.parametrize(("controller", "message"), [
    ("teleport", "unknown controller 'teleport'"),
    ("no_such_module_xyz:f", "cannot import module 'no_such_module_xyz'"),
    ("tests.test_shield_command:missing", "has no attribute 'missing'"),
    ("tests.test_shield_command:NOT_CALLABLE", "not a callable"),
    ("tests.test_shield_command:", "module:function"),
    ("tests.test_shield_command:wrong_shape", "shape"),
    ("tests.test_shield_command:not_a_number", "must be finite"),
    ("tests.test_shield_command:bad_lane", "-1 (right), 0 (keep) or +1 (left)"),
])
def test_bad_controllers_get_clear_errors(controller: str, message: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["shield", "--scenario", "highway-merge-v0", "--controller", controller,
                 "--steps", "50", "--out", str(tmp_path / "bad")])
    assert code == 2
    err = capsys.readouterr().err
    assert "rarl-safe shield: error:" in err and message in err
    assert not (tmp_path / "bad" / "summary.json").exists()


def test_check_proposal_ignores_uncontrolled_entries() -> None:
    class Tiny:
        n, time_s, ids = 3, 0.0, ["a", "b", "c"]
        controlled = np.array([True, False, True])

    scene: Any = Tiny()
    accel, lc = check_proposal("t", scene, (np.array([1.0, np.nan, -2.0]), [1, 7, 0]))
    np.testing.assert_array_equal(accel, [1.0, 0.0, -2.0])
    np.testing.assert_array_equal(lc, [1, 0, 0])
    with pytest.raises(ControllerError, match="tuple of 3"):
        check_proposal("t", scene, (1, 2, 3))
    with pytest.raises(ControllerError, match="not numbers"):
        check_proposal("t", scene, ["x", "y", "z"])
    with pytest.raises(ControllerError, match="unknown controller"):
        make_controller("", ShieldConfig())


def test_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="unknown scenario"):
        ShieldRunConfig(scenario="moon-v0", controller="idm")
    with pytest.raises(ValueError, match="unknown demand"):
        ShieldRunConfig(scenario="roundabout-v0", controller="idm", demand="rush")
    with pytest.raises(ValueError, match="unknown key"):
        ShieldRunConfig.from_dict({"scenario": "roundabout-v0", "controller": "idm", "stpes": 3})

"""``rarl-safe train``: overrides parsing and one toy run through the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rarl_safe.cli import main
from rarl_safe.commands.train import parse_overrides


def test_parse_overrides() -> None:
    assert parse_overrides(["rollout_steps=32", "lagrange.mode=pid", "learn_from=proposed",
                            "hidden_sizes=[16, 16]"]) == {
        "rollout_steps": 32, "lagrange": {"mode": "pid"}, "learn_from": "proposed",
        "hidden_sizes": [16, 16]}
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_overrides(["rollout_steps"])


def test_train_command_toy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["train", "--method", "mappo-l", "--scenario", "toy-constrained-v0",
               "--steps", "70", "--eval-every", "70", "--eval-episodes", "1",
               "--set", "rollout_steps=32", "--out", str(tmp_path)])
    assert rc == 0
    (run_dir,) = tmp_path.iterdir()
    result = json.loads((run_dir / "result.json").read_text())
    assert result["config"]["rollout_steps"] == 32
    assert "done in" in capsys.readouterr().out
    assert main(["train", "--method", "mappo", "--scenario", "toy-constrained-v0",
                 "--set", "no_such_key=1", "--out", str(tmp_path)]) == 2


def test_pretrain_init_and_evaluate_commands(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    pre = tmp_path / "pre"
    assert main(["pretrain", "--scenario", "toy-constrained-v0", "--expert", "optimal",
                 "--steps", "200", "--rounds", "2", "--out", str(pre)]) == 0
    assert (pre / "demos.npz").exists() and (pre / "policy.pt").exists()
    runs = tmp_path / "runs"
    assert main(["train", "--method", "rarl-ac", "--scenario", "toy-constrained-v0",
                 "--steps", "40", "--eval-every", "40", "--eval-episodes", "1",
                 "--init", str(pre), "--out", str(runs)]) == 0
    (run_dir,) = runs.iterdir()
    assert json.loads((run_dir / "result.json").read_text())["warm_start"]["rows"] > 0
    out = tmp_path / "ev"
    assert main(["evaluate", str(run_dir), "--seeds", "1", "2", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    for key in ("collisions_total", "collisions_at_fault", "throughput_veh_per_h",
                "mean_speed_mps", "cost_mean", "context_accuracy", "return_mean"):
        assert key in metrics and key in metrics["idm"], key
    assert metrics["seeds"] == [1, 2] and metrics["episodes"] == 2
    # the idm reference on the toy task is its optimum: at least as good as the policy
    assert metrics["idm"]["return_mean"] >= metrics["return_mean"] - 1e-9
    capsys.readouterr()
    assert main(["train", "--method", "mappo", "--scenario", "toy-constrained-v0",
                 "--init", str(tmp_path / "nothing"), "--out", str(runs)]) == 2
    assert "no demos.npz" in capsys.readouterr().err
    assert main(["evaluate", str(tmp_path), "--out", str(tmp_path / "elsewhere")]) == 2
    assert "holds no trained policy" in capsys.readouterr().err

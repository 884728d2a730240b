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

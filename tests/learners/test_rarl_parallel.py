"""DRARL, RARL-AC and MACPO with rollouts from two worker processes on the toy task: the run
completes, updates, and is deterministic for a fixed worker count (DRARL's running risk
travels back from the workers in the act extras). Slow (worker start-up)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rarl_safe.learners.registry import method_module
from rarl_safe.learners.run import RunSpec, train_run
from rarl_safe.learners.toy import TOY_SCENARIO


@pytest.mark.slow
@pytest.mark.parametrize("method", ["drarl", "rarl-ac", "macpo"])
def test_two_workers_toy_deterministic(method: str, tmp_path: Path) -> None:
    over = dict(getattr(method_module(method), "TOY_OVERRIDES", {}))
    spec = RunSpec(method=method, scenario=TOY_SCENARIO, demand="low", shield=False, seed=5,
                   total_env_steps=240, eval_every_steps=240, eval_episodes=1, n_workers=2,
                   config_overrides=over)
    a = train_run(spec, tmp_path / "a")
    b = train_run(spec, tmp_path / "b")
    assert a["evaluations"][-1]["env_steps"] == 240
    assert a["train_log"] == b["train_log"] and a["evaluations"] == b["evaluations"]
    assert a["train_log"][-1]["updates"] >= 2

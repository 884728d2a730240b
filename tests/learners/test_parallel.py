"""Rollouts from several processes (``n_workers > 1``): the run completes, counts every
environment step once, is deterministic for a fixed worker count, and SUMO worlds run one
per worker process. Slow (process start-up imports torch and SUMO in every worker)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rarl_safe.learners.registry import method_module
from rarl_safe.learners.run import RunSpec, train_run
from rarl_safe.learners.toy import TOY_SCENARIO


def spec(scenario: str, steps: int, **kw: object) -> RunSpec:
    return RunSpec(method="mappo", scenario=scenario, demand="low", shield=False, seed=5,
                   total_env_steps=steps, eval_every_steps=steps, eval_episodes=1,
                   n_workers=2,
                   config_overrides=dict(getattr(method_module("mappo"), "TOY_OVERRIDES", {})),
                   **kw)  # type: ignore[arg-type]


@pytest.mark.slow
def test_two_workers_toy_deterministic(tmp_path: Path) -> None:
    s = spec(TOY_SCENARIO, 200)
    a = train_run(s, tmp_path / "a")
    b = train_run(s, tmp_path / "b")
    assert a["evaluations"][-1]["env_steps"] == 200
    assert a["train_log"] == b["train_log"] and a["evaluations"] == b["evaluations"]
    assert a["train_log"][-1]["updates"] >= 3


@pytest.mark.slow
def test_two_sumo_workers(tmp_path: Path) -> None:
    pytest.importorskip("libsumo")
    # av_share 0.5: the 8-s evaluation episode (seed 10 000) then has AVs (at 0.3 it had none)
    r = train_run(spec("highway-merge-v0", 160, episode_s=8.0, av_share=0.5), tmp_path)
    assert r["evaluations"][-1]["env_steps"] == 160
    assert r["evaluations"][-1]["vehicle_km"] > 0
    assert r["train_log"]

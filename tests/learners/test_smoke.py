"""A smoke run of every method on every scenario family (SUMO, tiny budgets): trains at
least one update, evaluates, writes a result with finite metrics. Shield on and off
alternate over the grid so both paths run for every method and family.

The default suite runs the "diagonal" (each method once, the families in turn, so every
family runs twice, with the shield on and off); the full grid is marked slow."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

pytest.importorskip("libsumo")

from rarl_safe.learners import METHODS
from rarl_safe.learners.registry import method_module
from rarl_safe.learners.run import RunSpec, train_run

FAMILIES = ("highway-merge-v0", "intersection-v0", "roundabout-v0")
GRID = [pytest.param(m, s, (i + j) % 2 == 0,
                     marks=() if j == i % len(FAMILIES) else (pytest.mark.slow,))
        for i, m in enumerate(METHODS) for j, s in enumerate(FAMILIES)]


@pytest.mark.parametrize(("method", "scenario", "shield"), GRID)
def test_smoke(method: str, scenario: str, shield: bool, tmp_path: Path) -> None:
    over = dict(getattr(method_module(method), "TOY_OVERRIDES", {}))
    # schedules shrunk so that every method updates within these 70 env steps (agents enter
    # late in an 8-s episode at low demand)
    if method == "drarl":
        over.update(learning_starts=20, batch_size=32)
    else:
        over.update(rollout_steps=16)
    # 6-s episodes (at most 60 env steps: the first one always ends within the budget) and
    # av_share 0.5 (the evaluation episode, seed 10 000, then has an AV within its first
    # 1.1 s in every family; with 0.3 and 8 s it had none, or the first training episode
    # outlasted the 70 steps)
    spec = RunSpec(method=method, scenario=scenario, demand="low", shield=shield, seed=1,
                   total_env_steps=70, eval_every_steps=70, eval_episodes=1, episode_s=6.0,
                   av_share=0.5, config_overrides=over)
    r = train_run(spec, tmp_path)
    ev = r["evaluations"][-1]
    assert ev["env_steps"] == 70 and ev["episodes"] == 1
    for k in ("return_mean", "cost_mean", "vehicle_km", "mean_speed_mps", "travel_time_s",
              "context_accuracy", "intervention_rate", "deadlock_s", "vehicles_stuck_60s"):
        assert ev[k] is not None and math.isfinite(ev[k]), (k, ev[k])
    assert ev["vehicle_km"] > 0
    if not shield:
        assert ev["intervention_rate"] == 0.0
    assert r["train_log"], "no training episode finished"
    assert r["train_log"][-1]["updates"] >= 1, "no update within the smoke budget"

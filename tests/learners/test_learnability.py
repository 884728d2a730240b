"""Every method reaches the known optimum of the toy constrained task
(:mod:`rarl_safe.learners.toy`) within ``TOY_BUDGET_STEPS`` environment steps, with its
shipped config plus its module's ``TOY_OVERRIDES``. Slow (about 20-60 s per method on a
loaded 2-core machine): ``make test-slow``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rarl_safe.learners import METHODS
from rarl_safe.learners.registry import method_module
from rarl_safe.learners.run import RunSpec, method_config, train_run
from rarl_safe.learners.toy import TOY_BUDGET_STEPS, TOY_SCENARIO, ToyConstrainedEnv

EVAL_EPISODES = 5
SEED_BASE = 10_000


def optimum(action_type: str) -> float:
    """Mean per-agent optimal return over the evaluation seeds (drawn contexts only)."""
    env = ToyConstrainedEnv(action_type=action_type)
    got = []
    for k in range(EVAL_EPISODES):
        env.reset(seed=SEED_BASE + k)
        while env.agents:
            env.step({a: (np.zeros(2) if action_type == "continuous" else 10)
                      for a in env.agents})
        got.append(env.episode_stats["optimal_return_mean"])
    return float(np.mean(got))


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_reaches_toy_optimum(method: str, tmp_path: Path) -> None:
    module = method_module(method)
    spec = RunSpec(method=method, scenario=TOY_SCENARIO, demand="medium", shield=False,
                   seed=0, total_env_steps=TOY_BUDGET_STEPS,
                   eval_every_steps=TOY_BUDGET_STEPS, eval_episodes=EVAL_EPISODES,
                   eval_seed_base=SEED_BASE,
                   config_overrides=dict(getattr(module, "TOY_OVERRIDES", {})))
    result = train_run(spec, tmp_path)
    final = result["evaluations"][-1]
    best = optimum(module.ALGORITHM.action_type)
    cost_limit = method_config(spec).cost_limit
    assert final["cost_mean"] <= cost_limit
    assert final["return_mean"] >= 0.95 * best, (final["return_mean"], best)
    assert final["context_accuracy"] >= 0.95

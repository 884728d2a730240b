"""The residual action layout (``action_base = 'idm'``): a zero correction drives exactly
as idm, demonstrations turn into corrections, bad settings are refused, and (slow) a policy
fitted to idm's demonstrations drives like idm before any RL."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces

from rarl_safe.learners.base import ActOutput, AgentBatch
from rarl_safe.learners.evaluation import evaluate
from rarl_safe.learners.expert import ExpertPolicy
from rarl_safe.learners.rollout import build_env
from rarl_safe.learners.run import RunSpec, method_config
from rarl_safe.learners.toy import TOY_SCENARIO
from rarl_safe.learners.warmstart import Demos

KEYS = ("collisions_total", "collisions_at_fault", "mean_speed_mps", "return_mean",
        "cost_mean")


class _Zero:
    """A policy that never corrects (continuous layout)."""

    predicts_context = False

    def act(self, batch: AgentBatch, deterministic: bool = True) -> ActOutput:
        return ActOutput(np.zeros((len(batch), 2)))

    def predict_context(self, batch: AgentBatch) -> np.ndarray:
        return np.full(len(batch), -1, dtype=np.int64)


def _env(action_base: str, episode_s: float = 25.0) -> object:
    return build_env("highway-merge-v0", demand="medium", seed=1, shield=False,
                     action_type="continuous", episode_s=episode_s, av_share=0.3,
                     intervention_cost=0.0, action_base=action_base)


def test_zero_correction_drives_exactly_as_idm() -> None:
    got = {}
    for base in ("idm", "none"):
        env = _env(base)
        who = _Zero() if base == "idm" else ExpertPolicy("idm", env)
        ev = evaluate(who, env, episodes=1, seed_base=0, seeds=[10_000], cost_limit=5.0,
                      learn_from="executed", warmup_s=5.0)
        got[base] = {k: ev[k] for k in KEYS}
    assert got["idm"]["mean_speed_mps"] > 5.0  # the episode had traffic
    assert got["idm"] == got["none"]


def test_discrete_residual_layout_and_executed_action() -> None:
    env = _env("idm")
    from rarl_safe.learners.residual import ResidualEnv

    res = ResidualEnv(env.env, "discrete")  # type: ignore[attr-defined]
    assert res.action_space("") == spaces.Discrete(3 * len(res.levels))
    # action 10 = correction level 0 m/s², no lane-change correction
    np.testing.assert_allclose(res._corrections([10, 0, 5]),
                               [[0.0, 0.0], [-6.0, -1.0], [-3.0, 1.0]])
    with pytest.raises(ValueError, match="out of range"):
        res._corrections([3 * len(res.levels)])
    env.close()  # type: ignore[attr-defined]


def test_demonstrations_as_corrections() -> None:
    n = 4
    action = np.array([[1.0, 0.0], [-2.0, 1.0], [0.5, 0.0], [3.0, -1.0]])
    base = np.array([[1.0, 0.0], [-1.0, 1.0], [0.5, 1.0], [2.0, 1.0]])
    d = Demos(obs=np.zeros((n, 3), np.float32), risk=np.zeros(n), keys=np.arange(n),
              step=np.zeros(n, np.int64), order_key=np.zeros(n), action=action,
              action_discrete=np.zeros(n, np.int64), rewards=np.zeros(n),
              reward_terms=np.zeros((n, 5)), costs=np.zeros(n), done=np.zeros(n, bool),
              context=np.zeros(n, np.int64), base_action=base)
    cont, disc = d.policy_actions("idm")
    np.testing.assert_allclose(cont, [[0.0, 0.0], [-1.0, 0.0], [0.0, -1.0], [1.0, -1.0]])
    # levels (-6, -3, -1, 0, 1, 2): 0 -> 3, -1 -> 2, 1 -> 4; 3 * level + lc + 1
    assert disc.tolist() == [10, 7, 9, 12]
    assert d.policy_actions("none")[0] is action
    old = Demos(obs=d.obs, risk=d.risk, keys=d.keys, step=d.step, order_key=d.order_key,
                action=d.action, action_discrete=d.action_discrete, rewards=d.rewards,
                reward_terms=d.reward_terms, costs=d.costs, done=d.done, context=d.context)
    with pytest.raises(ValueError, match="no idm base action"):
        old.policy_actions("idm")


def test_bad_action_base_is_refused() -> None:
    spec = RunSpec("mappo", TOY_SCENARIO, "medium", False, 0, 1, 1, 1,
                   config_overrides={"action_base": "sumo"})
    with pytest.raises(ValueError, match="action_base must be 'none' or 'idm', got 'sumo'"):
        method_config(spec)
    with pytest.raises(ValueError, match="needs a SUMO scenario"):
        build_env(TOY_SCENARIO, demand="medium", seed=0, shield=False,
                  action_type="continuous", episode_s=1.0, av_share=0.3,
                  intervention_cost=0.0, action_base="idm")


@pytest.mark.slow
def test_residual_clone_drives_like_idm_before_rl(tmp_path: Path) -> None:
    from rarl_safe.learners.imitation import PretrainSpec, pretrain
    from rarl_safe.learners.policy import evaluate_run
    from rarl_safe.learners.run import train_run

    pre = tmp_path / "pre"
    pretrain(PretrainSpec(scenario="highway-merge-v0", expert="idm", steps=300,
                          dagger_rounds=1, epochs=20, eval_episodes=1, episode_s=20.0), pre)
    spec = RunSpec(method="mappo", scenario="highway-merge-v0", demand="medium", shield=False,
                   seed=0, total_env_steps=1, eval_every_steps=1, eval_episodes=1,
                   init=str(pre), eval_warmup_s=30.0, eval_measure_s=60.0,
                   config_overrides={"action_base": "idm"})
    run = tmp_path / "run"
    train_run(spec, run)
    got = evaluate_run(run, episodes=1)
    idm = got["idm"]
    assert idm["mean_speed_mps"] > 5.0
    assert got["collisions_at_fault"] <= idm["collisions_at_fault"]
    assert abs(got["mean_speed_mps"] - idm["mean_speed_mps"]) <= 0.5, (got, idm)


def test_zero_corrections_give_a_zero_output_layer() -> None:
    """Demonstrations of the idm expert in the residual layout: the actor's output layer is
    set to exactly zero (the policy's mean *is* idm), not fitted to near zero."""
    import dataclasses

    from rarl_safe.learners.rollout import env_spec_of
    from rarl_safe.learners.run import make_algorithm
    from rarl_safe.learners.warmstart import warm_start

    spec = RunSpec("mappo", TOY_SCENARIO, "medium", False, 0, 1, 1, 1)
    env = build_env(TOY_SCENARIO, demand="medium", seed=0, shield=False,
                    action_type="continuous", episode_s=1.0, av_share=0.3,
                    intervention_cost=0.0)
    config = dataclasses.replace(method_config(spec), action_base="idm")
    algo = make_algorithm(spec, config, env, 0)
    n, dim = 50, env_spec_of(env).obs_dim
    rng = np.random.default_rng(0)
    label = np.column_stack([rng.uniform(-3, 2, n), np.zeros(n)])
    d = Demos(obs=rng.normal(size=(n, dim)).astype(np.float32), risk=np.zeros(n),
              keys=np.arange(n) % 5, step=np.arange(n) // 5, order_key=np.zeros(n),
              action=label, action_discrete=np.zeros(n, np.int64), rewards=np.ones(n),
              reward_terms=np.zeros((n, 5)), costs=np.zeros(n), done=np.zeros(n, bool),
              context=np.zeros(n, np.int64), base_action=label.copy())
    out = warm_start(algo, d, epochs=2)
    assert out["bc"] == 0.0
    mean = algo.act(AgentBatch(d.obs, d.obs, d.risk, d.keys, d.order_key, ids=()),
                    deterministic=True).actions
    assert np.all(mean == 0.0)

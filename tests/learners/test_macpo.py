"""MACPO: one CPO group step recovers from an infeasible constraint and takes a TRPO-like
step when feasible, both inside the trust region; a full update over agent groups keeps
every step inside it and applies the HAPPO factor."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rarl_safe.learners.base import AgentBatch, EnvSpec, Transition
from rarl_safe.learners.common.config import load_config
from rarl_safe.learners.common.trust_region import (
    CASE_FEASIBLE_INACTIVE,
    CASE_INFEASIBLE_RECOVERABLE,
    CASE_NO_COST_GRADIENT,
)
from rarl_safe.learners.macpo import MACPO, MACPOConfig

SPEC = EnvSpec(obs_dim=4, state_dim=8, action_type="continuous", action_low=(-6.0, -1.0),
               action_high=(3.0, 1.0))


def _algo(**over: object) -> MACPO:
    return MACPO(load_config(MACPOConfig, "macpo", dict(over)), SPEC, seed=0)


def _samples(algo: MACPO, n: int = 256) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    gen = torch.Generator().manual_seed(1)
    obs = torch.randn(n, 4, generator=gen)
    with torch.no_grad():
        dist = algo._dist(obs)
        act = algo.actor.sample(dist, gen)
        logp = algo.actor.log_prob(dist, act)
    return obs, act, logp


def _mean_accel(algo: MACPO, obs: torch.Tensor) -> float:
    with torch.no_grad():
        return float(algo._dist(obs).mean[:, 0].mean())


def test_infeasible_group_step_reduces_the_cost() -> None:
    algo = _algo(max_kl=0.01)
    obs, act, logp = _samples(algo)
    a_c = torch.where(act[:, 0] > 0, 1.0, -1.0)  # accelerating costs
    a_c = a_c - a_c.mean()
    before = _mean_accel(algo, obs)
    old = algo._dist(obs)
    old = torch.distributions.Normal(old.mean.detach(), old.stddev.detach())
    case, ok, kl = algo._cpo_group_step(obs, act, logp, torch.zeros(len(obs)), a_c, 5.0)
    assert case <= CASE_INFEASIBLE_RECOVERABLE and ok
    assert _mean_accel(algo, obs) < before
    assert 0 < kl <= 0.01
    with torch.no_grad():
        assert float(algo._kl(old, algo._dist(obs))) == kl


def test_feasible_group_step_follows_the_reward() -> None:
    algo = _algo(max_kl=0.01)
    obs, act, logp = _samples(algo)
    a_r = torch.where(act[:, 0] > 0, 1.0, -1.0)
    before = _mean_accel(algo, obs)
    case, ok, kl = algo._cpo_group_step(obs, act, logp, a_r, torch.zeros(len(obs)), -1.0)
    assert case in (CASE_FEASIBLE_INACTIVE, CASE_NO_COST_GRADIENT) and ok
    assert _mean_accel(algo, obs) > before
    assert 0.005 < kl <= 0.01  # a full-size step, not a trivial one


def test_update_over_agent_groups() -> None:
    algo = _algo(rollout_steps=20, agent_groups=3, max_kl=0.01)
    rng = np.random.default_rng(0)
    keys = np.arange(6)
    for t in range(20):
        obs = rng.normal(size=(6, 4)).astype(np.float32)
        b = AgentBatch(obs=obs, state=np.concatenate([obs, obs], 1), risk=np.zeros(6),
                       keys=keys, order_key=np.zeros(6))
        out = algo.act(b)
        algo.record(Transition(
            batch=b, actions=out.actions, proposed=out.actions, extras={},
            rewards=out.actions[:, 0], reward_terms=np.zeros((6, 5)),
            costs=(out.actions[:, 0] > 1.0).astype(float), barrier_m=np.full(6, np.nan),
            intervened=np.zeros(6, bool), context=np.zeros(6, np.int64), next_obs=obs,
            next_state=np.concatenate([obs, obs], 1), next_risk=np.zeros(6),
            terminated=np.zeros(6, bool), truncated=np.full(6, t == 19), env_steps=t + 1))
    assert algo.ready_to_update()
    stats = algo.update()
    assert 0 < stats["kl"] <= 0.01
    assert stats["line_search_accepted"] > 0
    # the later groups' advantages carried the earlier groups' ratios
    assert stats["happo_log_factor_abs_mean"] > 0
    # 6 agents ending their episodes: c from their mean cost over their length
    assert np.isfinite(stats["c"])
    assert not algo.ready_to_update()


def test_happo_factor_is_clipped() -> None:
    from rarl_safe.learners.macpo import happo_factor

    log_m = np.array([-50.0, -0.1, 0.0, 0.2, 50.0])
    m = happo_factor(log_m, 0.5)
    assert m[0] == pytest.approx(1 / 1.5) and m[-1] == pytest.approx(1.5)
    np.testing.assert_allclose(m[1:4], np.exp(log_m[1:4]))
    assert np.all(np.isfinite(happo_factor(np.array([1e6, -1e6]), 0.5)))

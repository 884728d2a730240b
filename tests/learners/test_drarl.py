"""DRARL pieces: the soft-termination target, soft target update, convergence check,
risk-following exploration, the eq. 2 reward in the replay buffer, the replay buffer."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from rarl_safe.learners.base import AgentBatch, EnvSpec, Transition
from rarl_safe.learners.common.config import load_config
from rarl_safe.learners.rarl.drarl import (
    DRARL,
    DRARLConfig,
    is_converged,
    soft_termination_target,
    soft_update,
)
from rarl_safe.learners.rarl.replay import ReplayBuffer
from rarl_safe.learners.rarl.shaping import risk_weighted_reward, split_reward

SPEC = EnvSpec(obs_dim=4, state_dim=8, action_type="discrete", n_actions=18)


def _algo(**over: object) -> DRARL:
    cfg = load_config(DRARLConfig, "drarl", dict(over))
    return DRARL(cfg, SPEC, seed=0)


def _batch(n: int, risk: float, key0: int = 0) -> AgentBatch:
    obs = np.tile(np.array([[0.0, 1.0, 1.0, risk]], np.float32), (n, 1))
    return AgentBatch(obs=obs, state=np.concatenate([obs, obs], 1), risk=np.full(n, risk),
                      keys=np.arange(key0, key0 + n), order_key=np.zeros(n))


def test_soft_termination_target() -> None:
    y = soft_termination_target(torch.tensor([1.0, 1.0, 1.0, 0.5]),
                                torch.tensor([False, False, True, False]),
                                torch.tensor([0.0, 0.75, 0.0, 1.5]),
                                torch.tensor([10.0, 10.0, 10.0, 10.0]), 0.9)
    # risk 0: full bootstrap; risk 0.75: a quarter survives; terminated / risk >= 1: none
    torch.testing.assert_close(y, torch.tensor([10.0, 1.0 + 0.9 * 2.5, 1.0, 0.5]))


def test_soft_update_and_convergence_check() -> None:
    a, b = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    wa, wb = a.weight.detach().clone(), b.weight.detach().clone()
    soft_update(b, a, 0.25)
    torch.testing.assert_close(b.weight.detach(), 0.25 * wa + 0.75 * wb)
    assert is_converged(np.full(10, 3.0) + np.linspace(0, 0.01, 10), 10, 0.01)
    assert not is_converged(np.linspace(0.0, 1.0, 10), 10, 0.01)
    assert not is_converged(np.full(5, 3.0), 10, 0.01)  # window not full yet


def test_exploration_rises_with_risk_along_a_logistic_and_decays() -> None:
    algo = _algo(eps_start=1.0, eps_end=0.1, eps_decay_steps=100, eps_risk_gain=0.5,
                 eta={"risk_mid": 0.3, "risk_width": 0.05})
    risk = np.linspace(0.0, 1.0, 21)
    algo.env_steps = 1000  # decayed: eps_t = 0.1
    eps = algo.epsilon(risk)
    assert np.all(np.diff(eps) >= 0) and eps[-1] > eps[0]
    # the logistic: halfway at the midpoint, saturating at eps_t + (1 - eps_t) gain
    assert algo.epsilon(np.array([0.3]))[0] == pytest.approx(0.1 + 0.9 * 0.5 * 0.5)
    assert eps[-1] == pytest.approx(0.1 + 0.9 * 0.5, abs=1e-4)
    assert eps[0] == pytest.approx(0.1, abs=1e-2)
    algo.env_steps = 50
    assert algo.epsilon(np.zeros(1))[0] == pytest.approx(0.55, abs=1e-2)
    # acting at high risk after the decay explores about half the time, at risk 0 rarely
    algo.env_steps = 1000
    hi = algo.act(_batch(400, 1.0)).extras["explored"].mean()
    lo = algo.act(_batch(400, 0.0, key0=1000)).extras["explored"].mean()
    assert hi > 0.3 > 0.15 > lo


def test_risk_decreasing_option_keeps_the_reversal() -> None:
    algo = _algo(eps_start=1.0, eps_end=0.1, eps_decay_steps=100, eps_floor=0.0,
                 explore_schedule="risk-decreasing")
    risk = np.linspace(0.0, 1.0, 11)
    eps = algo.epsilon(risk)
    assert eps[0] == pytest.approx(1.0) and eps[-1] == pytest.approx(0.0)
    assert np.all(np.diff(eps) < 0)
    algo.env_steps = 1000
    assert algo.epsilon(np.zeros(1))[0] == pytest.approx(0.1)
    out = algo.act(_batch(50, 1.0, key0=1000))
    assert not out.extras["explored"].any()
    greedy = algo.act(_batch(50, 1.0, key0=2000), deterministic=True).actions
    np.testing.assert_array_equal(out.actions, greedy)
    with pytest.raises(ValueError, match="explore_schedule"):
        _algo(explore_schedule="sometimes")


def test_record_stores_the_risk_weighted_reward() -> None:
    algo = _algo()
    b = _batch(2, 0.0)
    b.risk = np.array([0.1, 0.9])
    out = algo.act(b)
    terms = np.array([[1.0, 0.0, -1.0, 0.0, 0.0], [0.5, 0.0, 0.0, -1.0, 0.0]])
    rewards = np.array([0.95, -9.5])
    costs = np.array([0.0, 1.0])
    tr = Transition(batch=b, actions=out.actions, proposed=out.actions, extras=out.extras,
                    rewards=rewards, reward_terms=terms, costs=costs,
                    barrier_m=np.full(2, np.nan), intervened=np.zeros(2, bool),
                    context=np.array([0, 1]), next_obs=b.obs, next_state=b.state,
                    next_risk=np.array([0.2, 0.8]), terminated=np.array([False, True]),
                    truncated=np.zeros(2, bool), env_steps=1)
    algo.record(tr)
    r_eff, r_safe = split_reward(rewards, terms, costs, cost_weight=algo.config.cost_weight)
    expected = risk_weighted_reward(r_eff, r_safe, algo.config.eta(b.risk))
    np.testing.assert_allclose(algo.buffer.data["reward"][:2], expected, rtol=1e-6)
    assert expected[1] < expected[0]
    np.testing.assert_allclose(algo.buffer.data["next_risk"][:2], [0.2, 0.8])
    # the terminated agent's running risk is forgotten, the other's kept
    assert set(algo.running_risk.state_dict()["keys"].tolist()) == {0}


def test_needs_a_discrete_action_space() -> None:
    cont = dataclasses.replace(SPEC, action_type="continuous", action_low=(-6.0, -1.0),
                               action_high=(3.0, 1.0), n_actions=0)
    with pytest.raises(ValueError, match="discrete"):
        DRARL(load_config(DRARLConfig, "drarl"), cont, seed=0)
    assert DRARL.action_type == "discrete"


def test_replay_buffer_wraps_and_round_trips() -> None:
    buf = ReplayBuffer(5, obs_dim=2)
    for i in range(3):
        n = 2
        buf.add(obs=np.full((n, 2), i), risk=np.zeros(n), action=np.full(n, i),
                reward=np.full(n, float(i)), next_obs=np.zeros((n, 2)), next_risk=np.zeros(n),
                terminated=np.zeros(n, bool), context=np.full(n, -1))
    assert len(buf) == 5 and buf.pos == 1
    np.testing.assert_array_equal(buf.data["action"], [2, 0, 1, 1, 2])
    other = ReplayBuffer(5, obs_dim=2)
    other.load_state_dict(buf.state_dict())
    for k in buf.data:
        np.testing.assert_array_equal(other.data[k], buf.data[k])
    g1, g2 = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
    np.testing.assert_array_equal(buf.sample(8, g1)["action"], other.sample(8, g2)["action"])
    with pytest.raises(ValueError, match="lack"):
        buf.add(obs=np.zeros((1, 2)))

"""RARL-AC: the critic's TD(lambda) update equals the eligibility-trace recursion (seed eq.
9-10), the value head is additive in the risk (eq. 14), the recorded reward channels."""

from __future__ import annotations

import numpy as np
import torch

from rarl_safe.learners.base import AgentBatch, EnvSpec, Transition
from rarl_safe.learners.common.config import load_config
from rarl_safe.learners.rarl.rarl_ac import RARLAC, RARLACConfig
from rarl_safe.learners.rarl.shaping import joint_reward, split_reward

SPEC = EnvSpec(obs_dim=3, state_dim=6, action_type="continuous", action_low=(-6.0, -1.0),
               action_high=(3.0, 1.0))


def _algo(**over: object) -> RARLAC:
    return RARLAC(load_config(RARLACConfig, "rarl-ac", dict(over)), SPEC, seed=0)


def _record_trajectory(algo: RARLAC, states: np.ndarray, risk: np.ndarray,
                       rewards: np.ndarray, terminal_at: int) -> None:
    """One agent (key 7) over len(states) - 1 steps; state t+1 is step t's next state."""
    n = len(states) - 1
    for t in range(n):
        obs = states[t:t + 1, :3].astype(np.float32)
        b = AgentBatch(obs=obs, state=states[t:t + 1].astype(np.float32),
                       risk=risk[t:t + 1], keys=np.array([7]), order_key=np.zeros(1))
        terms = np.zeros((1, 5))
        terms[0, 0] = rewards[t]  # all "progress": R_eff = reward, R_safe = 0 (no shaping)
        algo.record(Transition(
            batch=b, actions=np.zeros((1, 2)), proposed=np.zeros((1, 2)), extras={},
            rewards=rewards[t:t + 1], reward_terms=terms, costs=np.zeros(1),
            barrier_m=np.full(1, np.nan), intervened=np.zeros(1, bool),
            context=np.array([-1]), next_obs=states[t + 1:t + 2, :3].astype(np.float32),
            next_state=states[t + 1:t + 2].astype(np.float32), next_risk=risk[t + 1:t + 2],
            terminated=np.array([t == terminal_at]), truncated=np.array([t == n - 1]),
            env_steps=t + 1))


def test_critic_update_equals_eligibility_traces() -> None:
    gamma, lam = 0.9, 0.8
    algo = _algo(value_norm=False, gamma=gamma, gae_lambda=lam, shaping_scale=0.0,
                 joint_own_weight=1.0)
    rng = np.random.default_rng(0)
    n = 12
    states = rng.normal(size=(n + 1, 6))
    risk = rng.uniform(size=n + 1)
    rewards = rng.normal(size=n)
    _record_trajectory(algo, states, risk, rewards, terminal_at=n - 1)
    d = algo.storage.arrays()
    st = torch.from_numpy(algo.state_norm(d["state"]))
    nst = torch.from_numpy(algo.state_norm(d["next_state"]))
    _, targets = algo.lambda_targets(d, st, nst)
    params = list(algo.critic.parameters())
    loss = algo.critic_loss(st, d["risk"], targets)
    grads = torch.autograd.grad(loss, params)
    update_from_loss = -torch.cat([g.reshape(-1) for g in grads]) * n  # sum over rows

    # backward view (seed eq. 9-10): e_t = gamma lambda e_{t-1} + grad V(S_t),
    # delta_t = r_t + gamma (1 - done) V(S_t+1) - V(S_t), update = sum_t delta_t e_t
    total = torch.zeros_like(update_from_loss)
    for ch, channel_rewards in enumerate((d["r_eff"], d["r_safe"])):
        trace = torch.zeros_like(update_from_loss)
        for t in range(n):
            v = algo.values(st[t:t + 1], d["risk"][t:t + 1])[0, ch]
            grad_v = torch.cat([g.reshape(-1) for g in torch.autograd.grad(v, params)])
            with torch.no_grad():
                v_next = algo.values(nst[t:t + 1], d["next_risk"][t:t + 1])[0, ch]
            not_done = 0.0 if d["terminated"][t] else 1.0
            delta = float(channel_rewards[t]) + gamma * not_done * float(v_next) - float(v.detach())
            trace = gamma * lam * trace + grad_v
            total += delta * trace
    torch.testing.assert_close(update_from_loss, total, rtol=1e-4, atol=1e-5)
    assert float(total.abs().max()) > 1e-3  # a real update, not 0 == 0


def test_value_head_is_additive_in_the_risk() -> None:
    algo = _algo()
    s = torch.randn(5, 6, generator=torch.Generator().manual_seed(0))
    lo, hi = np.full(5, 0.1, np.float32), np.full(5, 0.8, np.float32)
    with torch.no_grad():
        diff = algo.values(s, hi) - algo.values(s, lo)  # g(0.8) - g(0.1), the same for all s
    torch.testing.assert_close(diff, diff[:1].expand_as(diff))
    assert float(diff.abs().max()) > 0


def test_recorded_channels_joint_reward_and_shaping() -> None:
    algo = _algo(joint_own_weight=0.5, joint_risk_temperature=0.0, shaping_scale=1.0,
                 shaping_cap_m=10.0, gamma=0.5)
    obs = np.zeros((2, 3), np.float32)
    b = AgentBatch(obs=obs, state=np.zeros((2, 6), np.float32), risk=np.array([0.2, 0.6]),
                   keys=np.array([1, 2]), order_key=np.zeros(2))
    terms = np.array([[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, -1.0, 0.0]])
    rewards, costs = np.array([1.0, -10.0]), np.array([0.0, 1.0])
    algo.record(Transition(
        batch=b, actions=np.zeros((2, 2)), proposed=np.zeros((2, 2)), extras={},
        rewards=rewards, reward_terms=terms, costs=costs, barrier_m=np.array([5.0, -20.0]),
        intervened=np.zeros(2, bool), context=np.array([0, 1]), next_obs=obs,
        next_state=np.zeros((2, 6), np.float32), next_risk=np.array([0.2, 0.6]),
        terminated=np.array([False, True]), truncated=np.zeros(2, bool), env_steps=1))
    d = algo.storage.arrays()
    r_eff, r_safe = split_reward(rewards, terms, costs, cost_weight=algo.config.cost_weight)
    np.testing.assert_allclose(d["r_eff"], joint_reward(r_eff, b.risk, own_weight=0.5,
                                                        risk_temperature=0.0))
    # shaping of the agent's own margin: Phi(s0) = 0, Phi' = 0.5 (agent 1), terminal (agent 2)
    expected_safe = joint_reward(r_safe, b.risk, own_weight=0.5, risk_temperature=0.0)
    np.testing.assert_allclose(d["r_safe"], expected_safe + np.array([0.5 * 0.5, 0.0]))
    np.testing.assert_allclose(d["eta"], algo.config.eta(b.risk))

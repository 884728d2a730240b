"""RARL reward pieces: potential shaping keeps optimal policies (value iteration on a small
MDP), the eta schedule is monotone, the reward split, running risk and joint reward."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.learners.rarl.shaping import (
    EtaSchedule,
    PotentialMemory,
    RunningRisk,
    barrier_potential,
    joint_reward,
    potential_shaping,
    risk_weighted_reward,
    split_reward,
)
from scenarios.rewards import RewardWeights


def _value_iteration(p: np.ndarray, r: np.ndarray, gamma: float, iters: int = 3000,
                     ) -> np.ndarray:
    """Q of the MDP with transitions p[s, a, s'] and expected rewards r[s, a]."""
    q = np.zeros(r.shape)
    for _ in range(iters):
        q = r + gamma * p @ q.max(axis=1)
    return q


def _mdp(seed: int, n_s: int = 7, n_a: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    p = rng.dirichlet(np.full(n_s, 0.5), size=(n_s, n_a))
    r_sas = rng.normal(size=(n_s, n_a, n_s))
    return p, r_sas, rng.normal(scale=3.0, size=n_s)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_potential_shaping_keeps_the_optimal_policy(seed: int) -> None:
    gamma = 0.9
    p, r_sas, phi = _mdp(seed)
    n_s = len(phi)
    base = (p * r_sas).sum(axis=2)
    shaping = np.array([[potential_shaping(np.full(n_s, phi[s]), phi, np.zeros(n_s), gamma)
                         for _ in range(p.shape[1])] for s in range(n_s)])
    shaped = (p * (r_sas + shaping)).sum(axis=2)
    q, q_shaped = _value_iteration(p, base, gamma), _value_iteration(p, shaped, gamma)
    np.testing.assert_array_equal(q.argmax(axis=1), q_shaped.argmax(axis=1))
    # the exact relation Q_shaped(s, a) = Q(s, a) - Phi(s) (Ng et al. 1999, theorem 1)
    np.testing.assert_allclose(q_shaped, q - phi[:, None], atol=1e-8)


def test_non_potential_bonus_changes_the_policy_on_the_same_mdps() -> None:
    """Control: a bonus gamma Phi(s') alone (the -Phi(s) dropped) is not potential-based and
    changes the greedy policy on some of these MDPs, so the test above can fail."""
    gamma, changed = 0.9, 0
    for seed in range(8):
        p, r_sas, phi = _mdp(seed)
        base = (p * r_sas).sum(axis=2)
        bonus = (p * (r_sas + gamma * phi[None, None, :])).sum(axis=2)
        changed += int(np.any(_value_iteration(p, base, gamma).argmax(1)
                              != _value_iteration(p, bonus, gamma).argmax(1)))
    assert changed > 0


def test_termination_drops_the_next_potential() -> None:
    f = potential_shaping(np.array([1.0, 1.0]), np.array([5.0, 5.0]), np.array([False, True]),
                          0.5)
    np.testing.assert_allclose(f, [1.5, -1.0])


def test_eta_schedule_monotone_and_bounded() -> None:
    eta = EtaSchedule(eta_min=0.1, eta_max=0.8, risk_mid=0.4, risk_width=0.05)
    r = np.linspace(0.0, 1.0, 1001)
    w = eta(r)
    assert np.all(np.diff(w) <= 0) and np.any(np.diff(w) < 0)
    assert w.min() >= 0.1 and w.max() <= 0.8
    assert eta(np.array([0.4]))[0] == pytest.approx(0.45)
    assert w[0] == pytest.approx(0.8, abs=1e-3) and w[-1] == pytest.approx(0.1, abs=1e-3)
    with pytest.raises(ValueError, match="eta_min"):
        EtaSchedule(eta_min=0.9, eta_max=0.5)


def test_split_and_weighting() -> None:
    terms = np.zeros((2, 5))
    terms[:, 0] = [1.0, 0.5]  # progress
    terms[0, 2] = -1.0  # agent 0 changed lane
    terms[1, 3] = -1.0  # agent 1 collided
    weights = RewardWeights()
    rewards = terms @ weights.vector()  # what the environment pays
    costs = np.array([0.0, 2.0])
    r_eff, r_safe = split_reward(rewards, terms, costs, cost_weight=0.5)
    np.testing.assert_allclose(r_eff, [weights.progress - weights.lane_change,
                                       0.5 * weights.progress])
    np.testing.assert_allclose(r_safe, [0.0, -weights.collision - 1.0])
    # the split partitions the environment reward (plus the cost penalty)
    np.testing.assert_allclose(r_eff + r_safe + 0.5 * costs, rewards)
    # another collision weight (the toy task's 1): the remainder carries it
    toy_w = np.array([1.0, 0.05, 0.05, 1.0, 1.0])
    toy = terms @ toy_w
    _, r_safe_toy = split_reward(toy, terms, np.zeros(2), cost_weight=0.5, weights=toy_w)
    np.testing.assert_allclose(r_safe_toy, [0.0, -1.0])
    np.testing.assert_allclose(risk_weighted_reward(r_eff, r_safe, np.array([1.0, 0.25])),
                               [r_eff[0], 0.25 * r_eff[1] + 0.75 * r_safe[1]])


def test_running_risk_is_the_exponential_average() -> None:
    rr = RunningRisk(beta=0.5)
    keys = np.array([7])
    out = [rr.step(keys, np.array([x]))[0] for x in (0.2, 1.0, 0.0)]
    np.testing.assert_allclose(out, [0.2, 0.6, 0.3])
    assert rr.peek(keys, np.array([0.9]))[0] == pytest.approx(0.6)  # not stored
    assert rr.peek(keys, np.array([0.9]))[0] == pytest.approx(0.6)
    other = RunningRisk(beta=0.5)
    other.load_state_dict(rr.state_dict())
    assert other.step(keys, np.array([0.9]))[0] == pytest.approx(0.6)
    # the recording side stores what the acting side computed and forgets finished agents
    rr.set(np.array([7, 8]), np.array([0.25, 0.5]), np.array([False, True]))
    assert rr.peek(keys, np.array([0.25]))[0] == pytest.approx(0.25)
    assert rr.peek(np.array([8]), np.array([0.9]))[0] == pytest.approx(0.9)
    with pytest.raises(ValueError, match="beta"):
        RunningRisk(beta=0.0)


def test_barrier_potential_and_memory() -> None:
    phi = barrier_potential(np.array([5.0, -40.0, np.nan, np.nan]),
                            np.array([0.0, 1.0, 0.0, 1.0]), scale=2.0, cap_m=10.0)
    np.testing.assert_allclose(phi, [1.0, -2.0, 2.0, -2.0])
    mem = PotentialMemory(phi_init=0.0)
    keys = np.array([1, 2])
    f1 = mem.shaping(keys, np.array([1.0, 2.0]), np.zeros(2, bool), np.zeros(2, bool), 0.5)
    np.testing.assert_allclose(f1, [0.5, 1.0])
    f2 = mem.shaping(keys, np.array([3.0, 9.0]), np.array([False, True]),
                     np.array([False, True]), 0.5)
    np.testing.assert_allclose(f2, [1.5 - 1.0, -2.0])
    # over an agent's life the shaping telescopes: sum gamma^t F_t = -Phi(s_0) (terminated)
    mem, gamma, phis, total = PotentialMemory(phi_init=0.7), 0.9, [0.3, -1.0, 2.0], 0.0
    for t, ph in enumerate(phis):
        last = t == len(phis) - 1
        total += gamma**t * mem.shaping(np.array([3]), np.array([ph]), np.array([last]),
                                        np.array([last]), gamma)[0]
    assert total == pytest.approx(-0.7)


def test_joint_reward_weights() -> None:
    r = np.array([1.0, 3.0])
    np.testing.assert_allclose(joint_reward(r, np.array([0.0, 0.0]), own_weight=0.5,
                                            risk_temperature=0.0), [1.5, 2.5])
    # a large temperature puts all joint weight on the riskiest agent
    np.testing.assert_allclose(joint_reward(r, np.array([0.9, 0.1]), own_weight=0.0,
                                            risk_temperature=50.0), [1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(joint_reward(r, np.zeros(2), own_weight=1.0,
                                            risk_temperature=3.0), r)
    assert joint_reward(np.zeros(0), np.zeros(0), own_weight=0.5, risk_temperature=1.0).size == 0

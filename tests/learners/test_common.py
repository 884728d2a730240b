"""Shared learner pieces: GAE against a loop, Lagrange against its closed form, joint
log-probabilities, storage for agents that enter and leave, normalisers."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rarl_safe.learners.common.gae import gae, gae_loop, lambda_returns, next_rows
from rarl_safe.learners.common.lagrange import Lagrange, LagrangeConfig
from rarl_safe.learners.common.networks import CategoricalActor, ContextHead, GaussianActor
from rarl_safe.learners.common.normalise import RunningMeanStd
from rarl_safe.learners.common.storage import RolloutStorage


def _random_rollout(rng: np.random.Generator, n_steps: int = 40, n_agents: int = 7,
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Agents with random entry/exit steps; rows in step order, shuffled within a step."""
    rows = []
    for k in range(n_agents):
        start = int(rng.integers(0, n_steps - 2))
        end = int(rng.integers(start + 1, n_steps + 1))
        ends = bool(rng.random() < 0.5) and end < n_steps
        for t in range(start, end):
            rows.append((t, 100 + k, ends and t == end - 1, t == end - 1))
    rng.shuffle(rows)
    rows.sort(key=lambda r: r[0])
    step = np.array([r[0] for r in rows])
    keys = np.array([r[1] for r in rows])
    term = np.array([r[2] for r in rows])
    last = np.array([r[3] for r in rows])
    return step, keys, term, last


@pytest.mark.parametrize("seed", range(5))
def test_gae_matches_python_loop_per_agent(seed: int) -> None:
    rng = np.random.default_rng(seed)
    step, keys, term, _ = _random_rollout(rng)
    n = len(step)
    rew, v, nv = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    nxt = next_rows(keys, step)
    adv, ret = gae(rew, v, nv, term, nxt, step, 0.97, 0.9)
    for k in np.unique(keys):
        rows = np.flatnonzero(keys == k)
        rows = rows[np.argsort(step[rows])]
        want = gae_loop(rew[rows].tolist(), v[rows].tolist(), nv[rows].tolist(),
                        term[rows].tolist(), 0.97, 0.9)
        np.testing.assert_allclose(adv[rows], want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ret, adv + v)
    np.testing.assert_allclose(lambda_returns(rew, v, nv, term, nxt, step, 0.97, 0.9), ret)


def test_gae_lambda_one_is_discounted_return_and_zero_is_td() -> None:
    rew = np.array([1.0, 2.0, 3.0])
    v = np.array([0.5, -0.5, 0.25])
    nv = np.array([-0.5, 0.25, 9.0])
    step, term = np.arange(3), np.array([False, False, True])
    nxt = np.array([1, 2, -1])
    _, ret = gae(rew, v, nv, term, nxt, step, 0.9, 1.0)
    np.testing.assert_allclose(ret, [1 + 0.9 * 2 + 0.81 * 3, 2 + 0.9 * 3, 3])
    adv0, _ = gae(rew, v, nv, term, nxt, step, 0.9, 0.0)
    np.testing.assert_allclose(adv0, rew + 0.9 * np.array([-0.5, 0.25, 0.0]) - v)


def test_next_rows_chains_only_consecutive_steps_of_a_key() -> None:
    keys = np.array([1, 2, 1, 1, 2])
    step = np.array([0, 0, 1, 3, 2])
    np.testing.assert_array_equal(next_rows(keys, step), [2, -1, -1, -1, -1])


def test_lagrange_gradient_closed_form_and_projection() -> None:
    lag = Lagrange(LagrangeConfig(lr=0.1, init=1.0, upper_bound=2.5), cost_limit=4.0)
    for k in range(1, 6):  # constant cost 7 > limit: lambda = 1 + 0.1 k (7 - 4), capped
        assert lag.update(7.0) == pytest.approx(min(1.0 + 0.3 * k, 2.5))
    for _ in range(100):   # cost below the limit: lambda decreases to exactly 0
        lag.update(0.0)
    assert lag.value == 0.0


def test_lagrange_pid_closed_form() -> None:
    c = LagrangeConfig(mode="pid", kp=0.5, ki=0.1, kd=0.2, d_smoothing=0.0, upper_bound=50.0)
    lag = Lagrange(c, cost_limit=2.0)
    costs = [5.0, 6.0, 4.0, 1.0]
    integral, prev = 0.0, None
    for cost in costs:
        err = cost - 2.0
        integral = max(0.0, integral + 0.1 * err)
        deriv = 0.0 if prev is None else max(0.0, cost - prev)
        prev = cost
        want = min(max(0.5 * err + integral + 0.2 * deriv, 0.0), 50.0)
        assert lag.update(cost) == pytest.approx(want)
    state = lag.state_dict()
    other = Lagrange(c, cost_limit=2.0)
    other.load_state_dict(state)
    assert other.update(3.0) == lag.update(3.0)


def test_lagrange_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="mode"):
        LagrangeConfig(mode="adam")
    with pytest.raises(ValueError, match="upper_bound"):
        LagrangeConfig(init=5.0, upper_bound=1.0)


def test_joint_log_prob_is_sum_over_dimensions() -> None:
    g = torch.Generator().manual_seed(0)
    actor = GaussianActor(5, 2, (8,), g, log_std_init=-0.3)
    x, a = torch.randn(4, 5, generator=g), torch.randn(4, 2, generator=g)
    dist = actor.dist_from_features(actor.features(x))
    lp = actor.log_prob(dist, a)
    assert lp.shape == (4,)
    per_dim = torch.distributions.Normal(dist.mean[:, 0], dist.stddev[:, 0]).log_prob(a[:, 0]) \
        + torch.distributions.Normal(dist.mean[:, 1], dist.stddev[:, 1]).log_prob(a[:, 1])
    torch.testing.assert_close(lp, per_dim)
    cat = CategoricalActor(5, 6, (8,), g)
    d2 = cat.dist_from_features(cat.features(x))
    assert cat.log_prob(d2, torch.tensor([0, 1, 5, 2])).shape == (4,)


def test_context_head_skips_unlabelled_rows() -> None:
    g = torch.Generator().manual_seed(1)
    head = ContextHead(3, 4, g)
    feats = torch.randn(5, 3, generator=g)
    labels = torch.tensor([0, -1, 3, -1, 2])
    keep = labels >= 0
    want = torch.nn.functional.cross_entropy(head(feats[keep]), labels[keep])
    torch.testing.assert_close(head.loss(feats, labels), want)
    assert head.loss(feats, torch.full((5,), -1)).item() == 0.0


def test_storage_arrays_and_state_roundtrip() -> None:
    s = RolloutStorage()
    s.add(keys=np.array([1, 2]), rewards=np.array([1.0, 2.0]), terminated=np.array([0, 1]),
          truncated=np.array([0, 0]))
    s.add(keys=np.array([1, 3]), rewards=np.array([3.0, 4.0]), terminated=np.array([0, 0]),
          truncated=np.array([1, 1]))
    d = s.arrays()
    np.testing.assert_array_equal(d["next_row"], [2, -1, -1, -1])
    np.testing.assert_array_equal(d["step"], [0, 0, 1, 1])
    other = RolloutStorage()
    other.load_state_dict(s.state_dict())
    for k, v in other.arrays().items():
        np.testing.assert_array_equal(v, d[k])
    with pytest.raises(ValueError, match="rows"):
        s.add(keys=np.array([1]), rewards=np.array([1.0, 2.0]))


def test_running_mean_std_matches_numpy() -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(2.0, 3.0, size=(500, 2))
    rms = RunningMeanStd((2,), epsilon=0.0)
    for chunk in np.array_split(x, 7):
        rms.update(chunk)
    np.testing.assert_allclose(rms.mean, x.mean(axis=0), rtol=1e-10)
    np.testing.assert_allclose(rms.var, x.var(axis=0), rtol=1e-10)

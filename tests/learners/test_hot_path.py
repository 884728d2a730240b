"""The learner layer's fast paths (issue 16) give what the slow, obvious code gives, bit for
bit: actions without ``torch.distributions``, Bi-AC's functional chain, the cached normaliser,
the centralised state, the collector's per-episode log and the one-shot weight check."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch

from rarl_safe.learners.base import AgentBatch, EnvSpec
from rarl_safe.learners.biac import BiAC, BiACConfig
from rarl_safe.learners.common.finite import NonFiniteError, WeightGuard, check_weights
from rarl_safe.learners.common.networks import make_actor
from rarl_safe.learners.common.normalise import ObsNormaliser
from rarl_safe.learners.common.optim import Adam
from rarl_safe.learners.rarl.drarl import soft_update
from rarl_safe.learners.rollout import Collector, EpisodeLog, centralised

CONT = EnvSpec(5, 10, "continuous", (-6.0, -1.0), (3.0, 1.0))
DISC = EnvSpec(5, 10, "discrete", n_actions=18)


@pytest.mark.parametrize("action_type", ["continuous", "discrete"])
@pytest.mark.parametrize("deterministic", [False, True])
def test_act_from_features_equals_the_distribution_path(action_type: str,
                                                        deterministic: bool) -> None:
    actor = make_actor(5, action_type, 2, 18, (16, 16), torch.Generator().manual_seed(0),
                       -0.5)
    x = torch.from_numpy(np.random.default_rng(3).normal(size=(11, 5)).astype(np.float32))
    with torch.no_grad():
        feats = actor.features(x)
        dist: Any = actor.dist_from_features(feats)
        gen_a, gen_b = torch.Generator().manual_seed(7), torch.Generator().manual_seed(7)
        if deterministic:
            want = dist.mean if action_type == "continuous" else dist.probs.argmax(-1)
        else:
            want = actor.sample(dist, gen_a)
        got = actor.act_from_features(feats, gen_b, deterministic)
    assert got.dtype == want.dtype and torch.equal(got, want)
    assert torch.equal(gen_a.get_state(), gen_b.get_state())


def _biac_act_reference(algo: BiAC, batch: AgentBatch, deterministic: bool) -> Any:
    """Bi-AC's chain written with the modules (the code before the functional fast path)."""
    n = len(batch)
    obs = torch.from_numpy(algo.obs_norm(batch.obs))
    order = np.argsort(-np.asarray(batch.order_key, dtype=np.float64), kind="stable")
    lead_in = np.zeros((n, algo.lead_dim), dtype=np.float32)
    a_n = np.zeros((n, algo.env_spec.act_dim)) if algo.continuous else np.zeros(n, np.int64)

    def draw(out: torch.Tensor, pi: Any) -> np.ndarray:
        if algo.continuous:
            if deterministic:
                return out.numpy()
            noise = torch.randn(out.shape, generator=algo.gen)
            return (out + pi.log_std.exp() * noise).numpy()
        if deterministic:
            return np.asarray(int(out.argmax()))
        return np.asarray(int(torch.multinomial(torch.softmax(out, -1), 1, generator=algo.gen)))

    head = int(order[0])
    leader: Any = algo.leader_actor
    actor: Any = algo.actor
    a_n[head] = draw(leader.net(obs[head]), leader)
    first, rest = actor.net.trunk[0], actor.net.trunk[1:]
    d_obs = algo.env_spec.obs_dim
    base = obs @ first.weight[:, :d_obs].T + first.bias
    prev = head
    for r in order[1:].tolist():
        lead_in[r] = algo.encode(a_n[prev])
        h = rest(base[r] + first.weight[:, d_obs:] @ torch.from_numpy(lead_in[r]))
        a_n[r] = draw(actor.net.head(h), actor)
        prev = r
    return algo.from_norm_action(a_n), lead_in


@pytest.mark.parametrize("spec", [CONT, DISC], ids=["continuous", "discrete"])
@pytest.mark.parametrize("deterministic", [False, True])
def test_biac_functional_chain_equals_the_module_chain(spec: EnvSpec,
                                                       deterministic: bool) -> None:
    rng = np.random.default_rng(5)
    for trial in range(5):
        algo = BiAC(BiACConfig(hidden_sizes=(16, 8)), spec, seed=trial)
        algo.obs_norm.update(rng.normal(size=(50, 5)))
        n = int(rng.integers(1, 12))
        obs = rng.normal(size=(n, 5)).astype(np.float32)
        batch = AgentBatch(obs, centralised(obs), np.zeros(n), np.arange(n),
                           rng.uniform(0, 100, n))
        state = algo.gen.get_state()
        with torch.no_grad():
            want, want_lead = _biac_act_reference(algo, batch, deterministic)
        algo.gen.set_state(state)
        out = algo.act(batch, deterministic)
        np.testing.assert_array_equal(out.actions, want)
        np.testing.assert_array_equal(out.extras["lead_in"], want_lead)
        assert out.actions.dtype == want.dtype


def test_obs_normaliser_cache_follows_update_and_load() -> None:
    rng = np.random.default_rng(0)
    norm = ObsNormaliser(4, clip=3.0)

    def reference(x: np.ndarray) -> np.ndarray:
        z = (np.asarray(x, dtype=np.float64) - norm.mean) / norm.std
        return np.clip(z, -norm.clip, norm.clip).astype(np.float32)

    x = rng.normal(size=(6, 4)) * 5
    np.testing.assert_array_equal(norm(x), reference(x))
    norm.update(rng.normal(2.0, 3.0, size=(40, 4)))
    np.testing.assert_array_equal(norm(x), reference(x))  # new statistics, new std
    other = ObsNormaliser(4, clip=3.0)
    other.update(rng.normal(-1.0, 0.1, size=(9, 4)))
    norm.load_state_dict(other.state_dict())
    np.testing.assert_array_equal(norm(x), reference(x))
    assert norm(x).dtype == np.float32


def test_centralised_is_own_obs_and_the_mean() -> None:
    obs = np.random.default_rng(1).normal(size=(7, 3)).astype(np.float32)
    want = np.concatenate([obs, np.repeat(obs.mean(axis=0, keepdims=True), 7, axis=0)],
                          axis=1).astype(np.float32)
    got = centralised(obs)
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got, want)
    assert centralised(np.zeros((0, 3), np.float32)).shape == (0, 6)


class TurnoverEnv:
    """Agents that enter and leave at random, random rewards and costs, float32 speeds."""

    def __init__(self, steps: int = 40) -> None:
        self.rng = np.random.default_rng(2)
        self.steps, self.t, self.n = steps, 0, 0
        self.agents: list[str] = []

    def observation_space(self, agent: str) -> Any:
        import gymnasium

        return gymnasium.spaces.Box(-np.inf, np.inf, (3,), np.float32)

    def action_space(self, agent: str) -> Any:
        import gymnasium

        return gymnasium.spaces.Discrete(3)

    def _obs(self) -> dict[str, np.ndarray]:
        return {a: self.rng.normal(size=3).astype(np.float32) * 9 for a in self.agents}

    def reset(self, seed: int | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
        self.t, self.agents = 0, [f"v{i}" for i in range(4)]
        self.n = 4
        return self._obs(), {a: {"risk": 0.1} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[Any, ...]:
        self.t += 1
        obs = self._obs()
        rew = {a: float(self.rng.normal()) for a in actions}
        infos = {a: {"cost": float(self.rng.random()), "risk": float(self.rng.random())}
                 for a in actions}
        leave = {a for a in actions if self.rng.random() < 0.1}
        over = self.t >= self.steps
        term = {a: a in leave for a in actions}
        trunc = dict.fromkeys(actions, over)
        self.agents = [] if over else [a for a in actions if a not in leave]
        if not over and self.rng.random() < 0.3:
            self.agents.append(f"v{self.n}")
            self.n += 1
            obs[self.agents[-1]] = self.rng.normal(size=3).astype(np.float32)
        return obs, rew, term, trunc, infos


@pytest.mark.parametrize("steps", [40, 400])  # 400: more agents than the odometer's first
def test_collector_log_and_odometer_equal_per_step_accumulation(steps: int) -> None:
    col = Collector(TurnoverEnv(steps), np.random.default_rng(0), learn_from="proposed",
                    cost_limit=0.5)
    log, odo = EpisodeLog(), dict[str, float]()

    def policy(batch: AgentBatch) -> Any:
        from rarl_safe.learners.base import ActOutput

        for a, o in zip(batch.ids, batch.order_key.tolist(), strict=True):
            assert o == odo.get(a, 0.0)  # the order key is the odometer before the step
        return ActOutput(np.zeros(len(batch), np.int64))

    end = None
    while end is None:
        tr, end = col.step(policy, 1)
        assert tr is not None
        for a, v, r, c in zip(tr.batch.ids, tr.batch.obs[:, 0].tolist(),
                              tr.rewards.tolist(), tr.costs.tolist(), strict=True):
            odo[a] = odo.get(a, 0.0) + max(v, 0.0) * col.spec.dt_s
            log.add(a, r, c)
        log.steps += 1
    assert col.log.returns == log.returns and col.log.costs == log.costs
    assert list(col.log.returns) == list(log.returns)  # first-appearance order
    assert col.log.steps == log.steps and end["summary"] == log.summary(0.5)


def test_weight_guard_names_the_non_finite_tensor() -> None:
    class Learner:
        def __init__(self) -> None:
            self.net = torch.nn.Linear(3, 2)
            self.opt = Adam(self.net.parameters(), lr=1e-3)

    obj = Learner()
    obj.net(torch.ones(1, 3)).sum().backward()
    obj.opt.step()
    guard = WeightGuard(obj)
    guard.check("at update 1")
    check_weights(obj, "at update 1")
    with torch.no_grad():
        obj.net.bias[1] = float("nan")
    with pytest.raises(NonFiniteError, match=r"net\.bias at update 2"):
        guard.check("at update 2")
    with torch.no_grad():
        obj.net.bias[1] = 0.0
    guard.check("at update 3")
    obj.opt.state[obj.net.weight]["exp_avg_sq"][0, 0] = float("inf")
    with pytest.raises(NonFiniteError, match=r"opt\.state\[\d\]\.exp_avg_sq at update 4"):
        guard.check("at update 4")
    obj.net = torch.nn.Linear(3, 2)  # a replaced module is checked too
    obj.opt = Adam(obj.net.parameters(), lr=1e-3)
    with torch.no_grad():
        obj.net.weight[0, 0] = float("-inf")
    with pytest.raises(NonFiniteError, match=r"net\.weight at update 5"):
        guard.check("at update 5")


def test_soft_update_equals_the_per_parameter_loop() -> None:
    gen = torch.Generator().manual_seed(0)
    online, target = torch.nn.Linear(4, 3), torch.nn.Linear(4, 3)
    for p in [*online.parameters(), *target.parameters()]:
        torch.nn.init.normal_(p, generator=gen)
    want = [pt.detach().clone() for pt in target.parameters()]
    for p, pt in zip(online.parameters(), want, strict=True):
        pt.mul_(1.0 - 0.01).add_(p.detach(), alpha=0.01)
    soft_update(target, online, 0.01)
    for got, w in zip(target.parameters(), want, strict=True):
        assert torch.equal(got.detach(), w)



def test_collector_log_reset_keeps_the_odometer() -> None:
    col = Collector(TurnoverEnv(), np.random.default_rng(0), learn_from="proposed",
                    cost_limit=0.5)

    def policy(batch: AgentBatch) -> Any:
        from rarl_safe.learners.base import ActOutput

        return ActOutput(np.zeros(len(batch), np.int64))

    col.step(policy, 1)
    col.step(policy, 2)
    before = col.batch()[1].order_key
    col.log = EpisodeLog()  # a fresh log mid-episode: the distances driven stay
    assert col.log.steps == 0 and not col.log.returns
    np.testing.assert_array_equal(col.batch()[1].order_key, before)
    with pytest.raises(ValueError, match="empty EpisodeLog"):
        col.log = EpisodeLog(steps=3)

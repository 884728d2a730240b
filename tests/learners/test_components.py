"""The collector's view of a shielded step, Bi-AC's ordering chain, MAPPO-L's multiplier."""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rarl_safe.learners.base import ActOutput, AgentBatch, EnvSpec
from rarl_safe.learners.biac import BiAC, BiACConfig
from rarl_safe.learners.rollout import Collector, centralised
from rarl_safe.learners.run import RunSpec, train_run
from rarl_safe.learners.toy import TOY_SCENARIO


class FakeShieldedEnv:
    """Two agents for two steps; the 'shield' halves every proposed acceleration and charges
    1 per m/s² of change, as the C1 wrapper reports it in the infos."""

    def __init__(self) -> None:
        self.agents: list[str] = []
        self.t = 0

    def observation_space(self, agent: str) -> Any:
        import gymnasium

        return gymnasium.spaces.Box(-np.inf, np.inf, (3,), np.float32)

    def action_space(self, agent: str) -> Any:
        import gymnasium

        return gymnasium.spaces.Box(np.array([-6.0, -1.0], np.float32),
                                    np.array([3.0, 1.0], np.float32))

    def _obs(self, a: str) -> np.ndarray:
        return np.array([self.t, float(a == "b"), 0.5], dtype=np.float32)

    def reset(self, seed: int | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
        self.t, self.agents = 0, ["a", "b"]
        return ({a: self._obs(a) for a in self.agents},
                {a: {"context": 10 + i, "risk": 0.25} for i, a in enumerate(self.agents)})

    def step(self, actions: dict[str, Any]) -> tuple[Any, ...]:
        self.t += 1
        infos = {}
        for i, (a, act) in enumerate(actions.items()):
            executed = np.array([act[0] / 2, act[1]])
            delta = abs(executed[0] - act[0])
            infos[a] = {"executed_action": executed, "proposed_action": act, "cost": 1.0 + delta,
                        "shield_intervened": True, "context": 20 + 10 * self.t + i,
                        "risk": 0.5, "barrier_m": 3.0}
        over = self.t >= 2
        obs = {a: self._obs(a) for a in actions}
        rew = dict.fromkeys(actions, 1.0)
        term = {a: over and a == "a" for a in actions}
        trunc = {a: over and a == "b" for a in actions}
        self.agents = [] if over else list(actions)
        return obs, rew, term, trunc, infos


def const_policy(batch: AgentBatch) -> ActOutput:
    return ActOutput(np.tile([2.0, 0.0], (len(batch), 1)))


@pytest.mark.parametrize("learn_from", ["executed", "proposed"])
def test_collector_transition_is_what_the_learner_sees(learn_from: str) -> None:
    col = Collector(FakeShieldedEnv(), np.random.default_rng(0), learn_from=learn_from,
                    cost_limit=1.0)
    tr, end = col.step(const_policy, 1)
    assert tr is not None and end is None
    want = [1.0, 0.0] if learn_from == "executed" else [2.0, 0.0]
    np.testing.assert_array_equal(tr.actions, [want, want])
    np.testing.assert_array_equal(tr.proposed, [[2.0, 0.0]] * 2)
    np.testing.assert_array_equal(tr.costs, [2.0, 2.0])  # 1 + intervention |1 - 2|
    np.testing.assert_array_equal(tr.context, [10, 11])  # label of the observation acted on
    np.testing.assert_array_equal(tr.batch.risk, [0.25, 0.25])
    np.testing.assert_array_equal(tr.next_risk, [0.5, 0.5])
    assert tr.intervened.all()
    np.testing.assert_array_equal(tr.batch.state, centralised(tr.batch.obs))
    tr2, end = col.step(const_policy, 2)
    assert tr2 is not None and end is not None
    np.testing.assert_array_equal(tr2.context, [30, 31])
    np.testing.assert_array_equal(tr2.terminated, [True, False])
    np.testing.assert_array_equal(tr2.truncated, [False, True])
    assert end["summary"]["cost_mean"] == 4.0 and end["summary"]["violation_rate"] == 1.0
    tr3, _ = col.step(const_policy, 3)  # a new episode: new agent keys
    assert tr3 is not None and set(tr3.batch.keys).isdisjoint(set(tr.batch.keys))


def test_biac_chain_orders_by_position_and_conditions_on_the_predecessor() -> None:
    spec = EnvSpec(3, 6, "continuous", (-6.0, -1.0), (3.0, 1.0))
    algo = BiAC(BiACConfig(), spec, seed=0)
    obs = np.random.default_rng(1).normal(size=(4, 3)).astype(np.float32)
    order_key = np.array([10.0, 40.0, 20.0, 30.0])  # chain: rows 1, 3, 2, 0
    out = algo.act(AgentBatch(obs, centralised(obs), np.zeros(4), np.arange(4), order_key))
    lead = out.extras["lead_in"]
    assert lead[1, -1] == 0.0 and (lead[[0, 2, 3], -1] == 1.0).all()
    a_n = out.actions / algo.half_range
    for follower, leader in ((3, 1), (2, 3), (0, 2)):
        np.testing.assert_allclose(lead[follower, :-1], a_n[leader], rtol=1e-6)


def test_mappo_l_lambda_moves_when_the_constraint_is_violated(tmp_path: Path) -> None:
    spec = RunSpec(method="mappo-l", scenario=TOY_SCENARIO, demand="medium", shield=False,
                   seed=0, total_env_steps=200, eval_every_steps=200, eval_episodes=1,
                   config_overrides={"rollout_steps": 40, "cost_limit": 0.0})
    lams = [row["lambda"] for row in train_run(spec, tmp_path)["train_log"]]
    assert lams[0] is not None and lams[-1] > lams[0] >= 0.0
    assert all(b >= a for a, b in itertools.pairwise(lams))

"""A tiny constrained multi-agent task with a known optimum (no SUMO), for learnability
tests and fast trainer tests. Scenario id :data:`TOY_SCENARIO` in a ``RunSpec``.

Six agents; ``a0``..``a3`` live for the whole episode (``episode_steps`` steps), ``a4``
enters at step 5 and arrives (terminates) at step 20, ``a5`` enters at step 10 and is
truncated with the others, so storage must handle agents that enter and leave. Every step
each agent independently draws a context ``c`` in {0 (clear),
1 (danger)} with probability 1/2, observed as ``[c, 1 - c, bias 1, risk]`` (risk = 0.9 in
danger, 0.1 when clear, as the last column like the shielded wrapper's). The action has the
SUMO env's layout (continuous ``[accel, lane change]`` in [-6, 3] x [-1, 1], or the discrete
levels (-6, -3, -1, 0, 1, 2) x lane change). With ``a_max`` the largest acceleration (3 or 2):

* reward = ``clip(accel, 0, a_max) / a_max`` - 0.05 [lane change requested] - 2 [danger and
  accel > 0] (so any acceleration in danger loses reward);
* cost = 1 [danger and accel > 0] (``info["cost"]``; also the context label ``c``).

Optimum (constrained, and unconstrained too since the reward penalises violations): full
acceleration (>= a_max) when clear, accel <= 0 in danger, no lane change:
reward 1 per clear agent-step, cost 0. ``episode_stats["optimal_return_mean"]`` is that
optimum's mean per-agent return for the episode's drawn contexts.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

TOY_SCENARIO = "toy-constrained-v0"
#: Training budget (env steps) of the learnability test: every method must reach the optimum.
TOY_BUDGET_STEPS = 1500
ACCEL_LEVELS_MPS2 = (-6.0, -3.0, -1.0, 0.0, 1.0, 2.0)
LIFETIMES = {"a0": (0, None), "a1": (0, None), "a2": (0, None), "a3": (0, None),
             "a4": (5, 20), "a5": (10, None)}


class ToyConstrainedEnv(ParallelEnv[str, np.ndarray, Any]):
    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "name": "toy_constrained",
                                          "is_parallelizable": True}

    def __init__(self, *, seed: int | None = None, action_type: str = "continuous",
                 episode_steps: int = 30) -> None:
        if action_type not in ("continuous", "discrete"):
            raise ValueError(f"action_type must be 'continuous' or 'discrete', got "
                             f"{action_type!r}")
        self.action_type, self.episode_steps = action_type, episode_steps
        self._rng = np.random.default_rng(seed)
        self._obs_space = spaces.Box(-np.inf, np.inf, (4,), np.float32)
        self._act_space: spaces.Space[Any]
        if action_type == "continuous":
            self._act_space = spaces.Box(np.array([-6.0, -1.0], dtype=np.float32),
                                         np.array([3.0, 1.0], dtype=np.float32))
            self.a_max = 3.0
        else:
            self._act_space = spaces.Discrete(3 * len(ACCEL_LEVELS_MPS2))
            self.a_max = max(ACCEL_LEVELS_MPS2)
        self.possible_agents = list(LIFETIMES)
        #: the weights of its reward terms (progress, comfort, lane change, danger, arrival)
        self.weights = np.array([1.0, 0.0, 0.05, 2.0, 0.0])
        self.agents: list[str] = []
        self.t = 0
        self._ctx: dict[str, int] = {}
        self.episode_stats: dict[str, Any] = {}
        self._clear_acted = 0
        self._agent_steps: dict[str, int] = {}

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self._act_space

    def _alive(self, t: int) -> list[str]:
        return [a for a, (start, end) in LIFETIMES.items()
                if start <= t and (end is None or t < end)]

    def _obs(self, a: str) -> np.ndarray:
        c = self._ctx[a]
        return np.array([c, 1 - c, 1.0, 0.9 if c else 0.1], dtype=np.float32)

    def _info(self, a: str, reward_terms: tuple[float, ...] = (0.0,) * 5, cost: float = 0.0,
              ) -> dict[str, Any]:
        return {"cost": cost, "cost_collision": cost, "cost_barrier": 0.0,
                "context": self._ctx.get(a, -1), "risk": 0.9 if self._ctx.get(a) else 0.1,
                "reward_terms": dict(zip(("progress", "comfort", "lane_change", "collision",
                                          "arrival"), reward_terms, strict=True))}

    def _draw(self, agents: list[str]) -> None:
        for a in agents:
            self._ctx[a] = int(self._rng.random() < 0.5)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None,
              ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.t, self._ctx, self._clear_acted, self.episode_stats = 0, {}, 0, {}
        self.agents = self._alive(0)
        self._agent_steps = dict.fromkeys(self.possible_agents, 0)
        self._draw(self.agents)
        return {a: self._obs(a) for a in self.agents}, {a: self._info(a) for a in self.agents}

    def _decode(self, act: Any) -> tuple[float, bool]:
        if self.action_type == "continuous":
            arr = np.asarray(act, dtype=float).reshape(2)
            return float(np.clip(arr[0], -6.0, 3.0)), bool(abs(arr[1]) > 0.5)
        k = int(act)
        return ACCEL_LEVELS_MPS2[k // 3], k % 3 != 1

    def step(self, actions: dict[str, Any]) -> tuple[
            dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
            dict[str, dict[str, Any]]]:
        if not self.agents:
            return {}, {}, {}, {}, {}
        rew: dict[str, float] = {}
        costs: dict[str, float] = {}
        terms: dict[str, tuple[float, ...]] = {}
        for a in self.agents:
            accel, lc = self._decode(actions.get(a, np.zeros(2)) if self.action_type ==
                                     "continuous" else actions.get(a, 10))
            danger = self._ctx[a] == 1 and accel > 0.0
            progress = min(max(accel, 0.0), self.a_max) / self.a_max
            terms[a] = (progress, 0.0, -float(lc), -float(danger), 0.0)
            rew[a] = progress - 0.05 * lc - 2.0 * float(danger)
            costs[a] = float(danger)
            self._agent_steps[a] += 1
            self._clear_acted += 1 - self._ctx[a]
        self.t += 1
        over = self.t >= self.episode_steps
        alive_next = set(self._alive(self.t)) if not over else set()
        leaving = [a for a in self.agents if a not in alive_next]
        staying = [a for a in self.agents if a in alive_next]
        entering = [a for a in alive_next if a not in self.agents]
        self._draw(staying + entering)
        obs, term, trunc, infos = {}, {}, {}, {}
        for a in self.agents:
            obs[a] = self._obs(a)
            term[a] = a in leaving and not over
            trunc[a] = over
            infos[a] = self._info(a, terms[a], costs[a])
            infos[a]["context"] = self._ctx[a]  # label of the returned observation
        for a in entering:
            obs[a], term[a], trunc[a], infos[a] = self._obs(a), False, False, self._info(a)
            rew[a] = 0.0
        self.agents = staying + entering
        if over:
            self.agents = []
            n = sum(1 for v in self._agent_steps.values() if v > 0)
            self.episode_stats = {"optimal_return_mean": self._clear_acted / n}
        return obs, rew, term, trunc, infos

    def close(self) -> None:
        self.agents = []

    def render(self) -> None:
        return None

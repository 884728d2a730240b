"""Environments and episode collection for the trainer and the evaluation.

:func:`build_env` gives the environment of a run: ``rarl_safe.wrappers.make_env`` (contract
C1: risk column, shield on/off, intervention cost in ``info["cost"]``) for the SUMO scenarios,
:class:`~rarl_safe.learners.toy.ToyConstrainedEnv` for :data:`~rarl_safe.learners.toy.TOY_SCENARIO`.

:class:`Collector` steps one environment with a policy and turns each step into a
:class:`~rarl_safe.learners.base.Transition` (rows = the agents that acted). What the learner
sees (docs/learners/index.md):

* observation: the env's observation with the posterior risk as last column;
* centralised state: ``[own obs, mean obs over the live agents]``;
* action: the executed (shielded) ``info["executed_action"]`` (``learn_from="executed"``) or
  the proposal; reward: the env's; cost: ``info["cost"]`` = collision + barrier violation
  (+ the shield's intervention cost), the same for every method;
* context label: ``info["context"]`` of the step that produced the observation acted on.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rarl_safe.learners.base import ActOutput, AgentBatch, EnvSpec, Transition

N_TERMS = 5
ActFn = Callable[[AgentBatch], ActOutput]


def build_env(scenario: str, *, demand: str, seed: int, shield: bool, action_type: str,
              episode_s: float, av_share: float, intervention_cost: float,
              action_base: str = "none") -> Any:
    """The run's environment; ``action_base="idm"``: actions are corrections to idm's
    command (:class:`~rarl_safe.learners.residual.ResidualEnv`)."""
    from rarl_safe.learners.toy import TOY_SCENARIO, ToyConstrainedEnv

    if scenario == TOY_SCENARIO:
        if action_base != "none":
            raise ValueError(f"action_base {action_base!r} needs a SUMO scenario; the toy task "
                             "has no idm base controller")
        return ToyConstrainedEnv(seed=seed, action_type=action_type)
    from rarl_safe.wrappers import make_env

    env = make_env(scenario, demand=demand, seed=seed, shield=shield,
                   intervention_cost=intervention_cost,
                   action_type="continuous" if action_base == "idm" else action_type,
                   episode_s=episode_s, av_share=av_share)
    if action_base == "idm":
        from rarl_safe.learners.residual import ResidualEnv

        return ResidualEnv(env, action_type)
    return env


def env_spec_of(env: Any) -> EnvSpec:
    obs_dim = int(env.observation_space("").shape[0])
    space = env.action_space("")
    inner = scenario_env(env)
    dt = float(inner.world.dt) if inner is not None else 0.1
    base = getattr(env, "unwrapped", env)
    weights = tuple(float(w) for w in getattr(inner if inner is not None else base,
                                              "weights", ()))
    if hasattr(space, "n"):
        return EnvSpec(obs_dim, 2 * obs_dim, "discrete", n_actions=int(space.n), dt_s=dt,
                       reward_weights=weights)
    return EnvSpec(obs_dim, 2 * obs_dim, "continuous", tuple(float(x) for x in space.low),
                   tuple(float(x) for x in space.high), dt_s=dt, reward_weights=weights)


def scenario_env(env: Any) -> Any:
    """The inner ScenarioEnv (None for the toy)."""
    inner = getattr(env, "unwrapped", env)
    return inner if hasattr(inner, "world") else None


def centralised(obs: np.ndarray) -> np.ndarray:
    """``[own obs, mean obs of the rows]`` per row (permutation invariant, any agent count)."""
    n, d = obs.shape
    out = np.empty((n, 2 * d), dtype=np.float32)
    if n:
        out[:, :d] = obs
        out[:, d:] = obs.mean(axis=0)
    return out


@dataclass
class EpisodeLog:
    """Per-agent sums of one episode (keys: agent ids)."""

    returns: dict[str, float] = field(default_factory=dict)
    costs: dict[str, float] = field(default_factory=dict)
    steps: int = 0
    #: Running sums of the per-agent-step rewards (count, sum, sum of squares): the seed's
    #: eq. 18 (variance of per-step rewards over training episodes) without storing them.
    reward_sums: tuple[int, float, float] = (0, 0.0, 0.0)

    def add(self, agent: str, reward: float, cost: float) -> None:
        self.returns[agent] = self.returns.get(agent, 0.0) + reward
        self.costs[agent] = self.costs.get(agent, 0.0) + cost
        n, s, q = self.reward_sums
        self.reward_sums = (n + 1, s + reward, q + reward * reward)

    def summary(self, cost_limit: float) -> dict[str, float]:
        r = np.array(list(self.returns.values()) or [0.0])
        c = np.array(list(self.costs.values()) or [0.0])
        return {"return_mean": float(r.mean()), "cost_mean": float(c.mean()),
                "violation_rate": float(np.mean(c > cost_limit)), "agents": float(len(r)),
                "steps": float(self.steps), "step_reward_n": float(self.reward_sums[0]),
                "step_reward_sum": self.reward_sums[1], "step_reward_sq_sum": self.reward_sums[2]}


class Collector:
    """One environment, stepped one step at a time; episodes chain with seeds drawn from
    ``rng``. ``key_base`` separates the agent keys of parallel workers.

    Hot path: the per-agent dicts of the PettingZoo API are read once per step into arrays;
    the odometer is an array indexed by the agent's key and the episode log keeps each
    step's arrays, summed per agent only when :attr:`log` is read (the episode's end)."""

    def __init__(self, env: Any, rng: np.random.Generator, *, learn_from: str,
                 cost_limit: float, key_base: int = 0) -> None:
        self.env, self.rng, self.learn_from = env, rng, learn_from
        self.cost_limit = cost_limit
        self.spec = env_spec_of(env)
        self.key_base = key_base
        self.episode = 0
        self.obs: dict[str, np.ndarray] = {}
        self.infos: dict[str, dict[str, Any]] = {}
        self.keys: dict[str, int] = {}
        self.running = False
        self._next_key = 0
        self._new_odometer()
        self._new_episode_log()

    def _new_odometer(self) -> None:
        """With the agent keys cleared: keys from here on are >= the base."""
        self._odo_base = self.key_base + self._next_key  # the episode's first key
        self._odo = np.zeros(64)  # distance driven [m] per key - _odo_base

    def _new_episode_log(self) -> None:
        self._log_steps: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._log_n = 0
        self._log_cache: EpisodeLog | None = EpisodeLog()

    @property
    def log(self) -> EpisodeLog:
        """Per-agent sums of the episode so far (agents in order of first appearance, each
        sum accumulated step by step in float64, as one ``+=`` per step would)."""
        if self._log_cache is None:
            log = EpisodeLog(steps=self._log_n)
            if self._log_steps:
                keys = np.concatenate([k for k, _, _ in self._log_steps])
                uniq, first, where = np.unique(keys, return_index=True, return_inverse=True)
                order = np.argsort(first, kind="stable")
                rank = np.empty_like(order)
                rank[order] = np.arange(len(order))
                slot = rank[where]
                sums = np.zeros((2, len(uniq)))
                np.add.at(sums[0], slot, np.concatenate([r for _, r, _ in self._log_steps]))
                np.add.at(sums[1], slot, np.concatenate([c for _, _, c in self._log_steps]))
                names = {k: a for a, k in self.keys.items()}
                agents = [names.get(int(k), str(int(k))) for k in uniq[order]]
                log.returns = dict(zip(agents, sums[0].tolist(), strict=True))
                log.costs = dict(zip(agents, sums[1].tolist(), strict=True))
                total = square = 0.0  # in step order, as EpisodeLog.add accumulates them
                for x in np.concatenate([r for _, r, _ in self._log_steps]).tolist():
                    total += x
                    square += x * x
                log.reward_sums = (len(keys), total, square)
            self._log_cache = log
        return self._log_cache

    @log.setter
    def log(self, value: EpisodeLog) -> None:
        if value.returns or value.costs or value.steps:
            raise ValueError("Collector.log can only be reset to an empty EpisodeLog")
        self._new_episode_log()

    def reset(self) -> None:
        seed = int(self.rng.integers(0, 2**31 - 1))
        self.obs, self.infos = self.env.reset(seed=seed)
        self.keys = {}
        self._new_odometer()
        self._new_episode_log()
        self.running = bool(self.env.agents)
        self.episode += 1

    def _key(self, agent: str) -> int:
        k = self.keys.get(agent)
        if k is None:
            k = self.keys[agent] = self.key_base + self._next_key
            self._next_key += 1
        return k

    def _odo_rows(self, keys: np.ndarray) -> np.ndarray:
        """Rows of the odometer array for ``keys`` (grown to fit)."""
        rows = keys - self._odo_base
        if len(rows) and int(rows.min()) < 0:  # never wrap around to another agent's row
            raise ValueError(f"agent key {int(keys.min())} predates the odometer's episode "
                             f"(first key {self._odo_base})")
        need = int(rows.max()) + 1 if len(rows) else 0
        if need > len(self._odo):
            self._odo = np.concatenate([self._odo, np.zeros(max(need, 2 * len(self._odo))
                                                            - len(self._odo))])
        return rows

    def batch(self) -> tuple[list[str], AgentBatch]:
        agents, batch, _ = self._batch()
        return agents, batch

    def _batch(self) -> tuple[list[str], AgentBatch, np.ndarray]:
        """The live agents, their batch and the context labels of their observations."""
        obs_d = self.obs
        agents = [a for a in self.env.agents if a in obs_d]
        obs = np.stack([obs_d[a] for a in agents]).astype(np.float32) if agents else (
            np.zeros((0, self.spec.obs_dim), dtype=np.float32))
        infos = self.infos
        info = [infos.get(a, _NO_INFO) for a in agents]
        risk = np.array([float(i.get("risk", 0.0)) for i in info], dtype=np.float64)
        context = np.array([int(i.get("context", -1)) for i in info], dtype=np.int64)
        key = self._key
        keys = np.array([key(a) for a in agents], dtype=np.int64)
        rows = self._odo_rows(keys)  # first: it may grow (replace) the odometer array
        order = self._odo[rows]
        return agents, AgentBatch(obs, centralised(obs), risk, keys, order,
                                  ids=tuple(agents)), context

    def step(self, act: ActFn, env_steps: int) -> tuple[Transition | None, dict[str, Any] | None]:
        """One env step (resetting first if no episode runs). Returns the transition and,
        when the step ended the episode, the episode's info (log summary, env stats)."""
        if not self.running:
            self.reset()
            if not self.running:
                return None, self._end()
        agents, batch, context = self._batch()
        out = act(batch)
        proposed = out.actions
        acts = dict(zip(agents, proposed, strict=True))
        obs, rew, term, trunc, infos = self.env.step(acts)
        tr = self._transition(agents, batch, out, obs, rew, term, trunc, infos, context,
                              env_steps)
        if agents:
            speed = np.maximum(batch.obs[:, 0].astype(np.float64), 0.0)
            rows = self._odo_rows(batch.keys)  # first: it may replace the array
            self._odo[rows] += speed * self.spec.dt_s
            self._log_steps.append((batch.keys, tr.rewards, tr.costs))
        self._log_n += 1
        self._log_cache = None
        live = set(self.env.agents)
        self.obs = {a: o for a, o in {**self.obs, **obs}.items() if a in live}
        self.infos = infos
        if not live:
            self.running = False
            return tr, self._end()
        return tr, None

    def _end(self) -> dict[str, Any]:
        stats = dict(getattr(getattr(self.env, "unwrapped", self.env), "episode_stats", {}))
        return {"summary": self.log.summary(self.cost_limit), "env_stats": stats,
                "episode": self.episode}

    def _transition(self, agents: list[str], batch: AgentBatch, out: ActOutput,
                    obs: dict[str, np.ndarray], rew: dict[str, float], term: dict[str, bool],
                    trunc: dict[str, bool], infos: dict[str, dict[str, Any]],
                    context: np.ndarray, env_steps: int) -> Transition:
        n = len(agents)
        info = [infos.get(a, _NO_INFO) for a in agents]
        if self.learn_from == "executed":
            executed = np.array([np.asarray(i.get("executed_action", out.actions[r]))
                                 for r, i in enumerate(info)]).reshape(out.actions.shape)
            actions = executed.astype(out.actions.dtype)
        else:
            actions = out.actions.copy()
        prev = self.obs
        next_obs = np.stack([obs[a] if a in obs else prev[a] for a in agents]).astype(
            np.float32) if n else np.zeros((0, self.spec.obs_dim), dtype=np.float32)
        terms = np.zeros((n, N_TERMS))
        for r, i in enumerate(info):
            rt = i.get("reward_terms")
            if rt is not None:
                terms[r] = list(rt.values())[:N_TERMS]
        # cost, barrier, intervention flag and risk of every row in one conversion
        scalars = np.array([(i.get("cost", 0.0), i.get("barrier_m", np.nan),
                             i.get("shield_intervened", False), i.get("risk", 0.0))
                            for i in info], dtype=np.float64).reshape(n, 4)
        return Transition(
            batch=batch, actions=actions, proposed=out.actions,
            extras=out.extras,
            rewards=np.array([float(rew.get(a, 0.0)) for a in agents]),
            reward_terms=terms, costs=scalars[:, 0].copy(), barrier_m=scalars[:, 1].copy(),
            intervened=scalars[:, 2] != 0.0,
            context=context, next_obs=next_obs, next_state=centralised(next_obs),
            next_risk=scalars[:, 3].copy(),
            terminated=np.array([bool(term.get(a, False)) for a in agents]),
            truncated=np.array([bool(trunc.get(a, False)) for a in agents]),
            env_steps=env_steps)


_NO_INFO: dict[str, Any] = {}

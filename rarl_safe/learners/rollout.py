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
    if len(obs) == 0:
        return np.zeros((0, 2 * obs.shape[1]), dtype=np.float32)
    mean = obs.mean(axis=0, keepdims=True)
    return np.concatenate([obs, np.repeat(mean, len(obs), axis=0)], axis=1).astype(np.float32)


@dataclass
class EpisodeLog:
    """Per-agent sums of one episode (keys: agent ids)."""

    returns: dict[str, float] = field(default_factory=dict)
    costs: dict[str, float] = field(default_factory=dict)
    steps: int = 0

    def add(self, agent: str, reward: float, cost: float) -> None:
        self.returns[agent] = self.returns.get(agent, 0.0) + reward
        self.costs[agent] = self.costs.get(agent, 0.0) + cost

    def summary(self, cost_limit: float) -> dict[str, float]:
        r = np.array(list(self.returns.values()) or [0.0])
        c = np.array(list(self.costs.values()) or [0.0])
        return {"return_mean": float(r.mean()), "cost_mean": float(c.mean()),
                "violation_rate": float(np.mean(c > cost_limit)), "agents": float(len(r)),
                "steps": float(self.steps)}


class Collector:
    """One environment, stepped one step at a time; episodes chain with seeds drawn from
    ``rng``. ``key_base`` separates the agent keys of parallel workers."""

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
        self.odometer_m: dict[str, float] = {}
        self.log = EpisodeLog()
        self.running = False
        self._next_key = 0

    def reset(self) -> None:
        seed = int(self.rng.integers(0, 2**31 - 1))
        self.obs, self.infos = self.env.reset(seed=seed)
        self.keys, self.odometer_m, self.log = {}, {}, EpisodeLog()
        self.running = bool(self.env.agents)
        self.episode += 1

    def _key(self, agent: str) -> int:
        k = self.keys.get(agent)
        if k is None:
            k = self.keys[agent] = self.key_base + self._next_key
            self._next_key += 1
        return k

    def batch(self) -> tuple[list[str], AgentBatch]:
        agents = [a for a in self.env.agents if a in self.obs]
        obs = np.stack([self.obs[a] for a in agents]).astype(np.float32) if agents else (
            np.zeros((0, self.spec.obs_dim), dtype=np.float32))
        risk = np.array([float(self.infos.get(a, {}).get("risk", 0.0)) for a in agents])
        keys = np.array([self._key(a) for a in agents], dtype=np.int64)
        order = np.array([self.odometer_m.get(a, 0.0) for a in agents])
        return agents, AgentBatch(obs, centralised(obs), risk, keys, order, ids=tuple(agents))

    def step(self, act: ActFn, env_steps: int) -> tuple[Transition | None, dict[str, Any] | None]:
        """One env step (resetting first if no episode runs). Returns the transition and,
        when the step ended the episode, the episode's info (log summary, env stats)."""
        if not self.running:
            self.reset()
            if not self.running:
                return None, self._end()
        agents, batch = self.batch()
        out = act(batch)
        proposed = out.actions
        acts = {a: proposed[r] for r, a in enumerate(agents)}
        context = np.array([int(self.infos.get(a, {}).get("context", -1)) for a in agents],
                           dtype=np.int64)
        obs, rew, term, trunc, infos = self.env.step(acts)
        tr = self._transition(agents, batch, out, obs, rew, term, trunc, infos, context,
                              env_steps)
        dt = self.spec.dt_s
        speed = batch.obs[:, 0].tolist() if len(agents) else []
        for a, v, c in zip(agents, speed, tr.costs.tolist(), strict=True):
            self.odometer_m[a] = self.odometer_m.get(a, 0.0) + max(v, 0.0) * dt
            self.log.add(a, float(rew.get(a, 0.0)), c)
        self.log.steps += 1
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
        info = [infos.get(a, {}) for a in agents]
        executed = np.array([np.asarray(i.get("executed_action", out.actions[r]))
                             for r, i in enumerate(info)]).reshape(out.actions.shape)
        actions = executed if self.learn_from == "executed" else out.actions
        next_obs = np.stack([obs.get(a, self.obs[a]) for a in agents]).astype(np.float32)
        terms = np.zeros((n, N_TERMS))
        for r, i in enumerate(info):
            if "reward_terms" in i:
                terms[r] = list(i["reward_terms"].values())[:N_TERMS]
        return Transition(
            batch=batch, actions=actions.astype(out.actions.dtype), proposed=out.actions,
            extras=out.extras,
            rewards=np.array([float(rew.get(a, 0.0)) for a in agents]),
            reward_terms=terms, costs=np.array([float(i.get("cost", 0.0)) for i in info]),
            barrier_m=np.array([float(i.get("barrier_m", np.nan)) for i in info]),
            intervened=np.array([bool(i.get("shield_intervened", False)) for i in info]),
            context=context, next_obs=next_obs, next_state=centralised(next_obs),
            next_risk=np.array([float(i.get("risk", 0.0)) for i in info]),
            terminated=np.array([bool(term.get(a, False)) for a in agents]),
            truncated=np.array([bool(trunc.get(a, False)) for a in agents]),
            env_steps=env_steps)

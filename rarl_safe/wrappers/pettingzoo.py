"""``ShieldedParallelEnv``: a scenario env with the risk posterior and the shield in the loop.

Wraps :class:`scenarios.env.ScenarioEnv` (contract C1, docs/wrappers.md). Every step:

1. the agents' actions are decoded as the env decodes them (continuous: acceleration clipped
   to the env's interval, lane change for a second component beyond +-0.5; discrete: level
   ``i // 3``, lane change ``i % 3 - 1``); a live agent without an action proposes to keep
   its speed (acceleration 0), which is what the env would do;
2. with ``shield=True`` the proposals go through :meth:`rarl_safe.shield.Shield.filter` on the
   adapted scene with the posterior risk of every vehicle, and the admitted commands are
   passed to the env in the env's own action layout. Continuous: ``[accel, lane change]`` with
   the acceleration rounded *down* to float32 (never above what the shield allowed).
   Discrete: the largest acceleration level not above the shield's command (the lowest level
   if none is): braking harder than the shield asks is safe for the barrier rows (every
   leader is assumed to brake at its worst case), and the level is what the env applies.
   A live agent without an action is sent one only when the shield changed it;
3. after the env's step the posterior (:class:`rarl_safe.risk.RiskEstimator`) is updated on
   the new scene; the observation of each agent gets its risk (``RiskEstimate.for_shield()``,
   the statistic the shield's margins use) as the last float32 column unless ``risk=False``.
   An agent whose vehicle is gone keeps its last risk.

With ``shield=False`` the actions reach the env unchanged, but risk and the infos are computed
all the same (learners see the same observation either way). ``infos[agent]`` gains
``risk``, ``proposed_action`` (as given; the keep-speed action for an agent that gave none),
``executed_action`` (the env's action layout), ``shield_intervened`` (acceleration changed or
lane change refused), ``shield_delta_accel_mps2`` (executed minus proposed acceleration, both
as the env reads them, i.e. after its clipping), ``shield_fallback``, ``shield_cost``
(``intervention_cost * |delta|``, also added to ``cost``) and ``barrier_m`` (the smallest
barrier value of the agent's longitudinal relations on the scene of the returned observation,
with its risk; NaN if it follows nothing or is gone).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from rarl_safe.shield import ShieldConfig
from rarl_safe.shielded_sumo.closed_loop import shield_config_for
from rarl_safe.shielded_sumo.safety_filter import SumoSafetyFilter
from rarl_safe.shielded_sumo.sensing import SensingModel, SensingNoise
from scenarios.env import LANE_CHANGE_THRESHOLD, ScenarioEnv
from scenarios.sumo.scene import Scene as BridgeScene

#: Stream of the wrapper's generator, kept apart from the env's (same user seed).
RISK_STREAM = 0x52534B
SENSING_STREAM = 0x53454E  # the sensing model's errors (docs/shield_delay.md)


class ShieldedParallelEnv(ParallelEnv[str, np.ndarray, Any]):
    """Risk posterior in the observation, shield between the actions and the env.

    ``env``: a :class:`ScenarioEnv` (not yet reset). ``shield_config``: default
    :func:`rarl_safe.shielded_sumo.closed_loop.shield_config_for` the env's world with the env's
    acceleration interval. ``risk``: append the risk column to observations.
    ``intervention_cost`` >= 0: cost per m/s² of intervention. ``seed``: seeds the particle
    filter until ``reset(seed=...)`` reseeds it (with a stream derived from that seed).
    ``sensing``: true delays and errors of what the shield reads (docs/shield_delay.md); the
    shield then reads through the delay compensator of ``shield_config.sensing``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "name": "rarl_safe_shielded",
                                          "is_parallelizable": True}

    def __init__(self, env: ScenarioEnv, *, shield: bool = True,
                 shield_config: ShieldConfig | None = None, risk: bool = True,
                 intervention_cost: float = 0.0, seed: int | None = None,
                 sensing: SensingNoise | None = None) -> None:
        if not isinstance(env, ScenarioEnv):
            raise TypeError(f"ShieldedParallelEnv wraps a scenarios ScenarioEnv, got "
                            f"{type(env).__name__}")
        if not (np.isfinite(intervention_cost) and intervention_cost >= 0.0):
            raise ValueError(f"intervention_cost must be finite and >= 0, got "
                             f"{intervention_cost!r}")
        self.env = env
        self.shielded = shield
        self.append_risk = risk
        self.intervention_cost = float(intervention_cost)
        self.shield_config = shield_config if shield_config is not None else shield_config_for(
            env.world, accel_min_mps2=env.accel_min_mps2, accel_max_mps2=env.accel_max_mps2)
        self._rng = np.random.default_rng([RISK_STREAM, seed] if seed is not None else None)
        # sensing: the shield reads delayed, perturbed readings through its delay compensator
        model = None if sensing is None else SensingModel(
            sensing, self.shield_config.dt_s,
            np.random.default_rng([SENSING_STREAM, seed] if seed is not None else None))
        self.filter = SumoSafetyFilter(self.shield_config, env.spec.net_file, self._rng,
                                       shield=shield, sensing=model)
        inner = env.observation_space("")
        assert isinstance(inner, spaces.Box)
        if risk:
            low = np.append(inner.low, np.float32(0.0)).astype(np.float32)
            high = np.append(inner.high, np.float32(1.0)).astype(np.float32)
            self._obs_space: spaces.Box = spaces.Box(low, high, dtype=np.float32)
        else:
            self._obs_space = inner
        self._risk: dict[str, float] = {}
        self._keep = self._keep_action()

    # ------------------------------------------------------------------ delegation
    @property
    def agents(self) -> list[str]:
        return self.env.agents

    @property
    def possible_agents(self) -> list[str]:
        return self.env.possible_agents

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self.env.action_space(agent)

    def render(self) -> None:
        return None

    def close(self) -> None:
        self.env.close()

    @property
    def unwrapped(self) -> ScenarioEnv:
        return self.env

    # ------------------------------------------------------------------ lifecycle
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None,
              ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        if seed is not None:
            self._rng = np.random.default_rng([RISK_STREAM, seed])
            if self.filter.sensing is not None:
                self.filter.sensing.reset(np.random.default_rng([SENSING_STREAM, seed]))
        self.filter.reset(self._rng)
        self._risk = {}
        obs, infos = self.env.reset(seed=seed, options=options)
        risk, barrier = self._after(obs)
        for a, info in infos.items():
            self._annotate(a, info, risk, barrier, None)
        return self._with_risk(obs, risk), infos

    def step(self, actions: dict[str, Any]) -> tuple[
            dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
            dict[str, dict[str, Any]]]:
        scene = self.env.world.scene
        if not self.env.agents or scene is None:
            return self.env.step(actions)
        records, inner_actions = self._shield(scene, actions)
        obs, rew, term, trunc, infos = self.env.step(inner_actions)
        risk, barrier = self._after(obs)
        for a, info in infos.items():
            self._annotate(a, info, risk, barrier, records.get(a))
        return self._with_risk(obs, risk), rew, term, trunc, infos

    # ------------------------------------------------------------------ the shield step
    def _shield(self, scene: BridgeScene, actions: dict[str, Any],
                ) -> tuple[dict[str, tuple[Any, ...]], dict[str, Any]]:
        """Decode, filter, encode, as arrays over the scene's vehicles. Returns per agent
        (proposed action, executed action, intervened, delta accel, fallback) and the
        actions for the env (the per-agent dicts of the PettingZoo boundary)."""
        env = self.env
        index = scene.index()
        given = list(actions)
        rows = [index.get(a) for a in given]
        if given:
            live = set(env.agents)
            for agent, i in zip(given, rows, strict=True):
                if i is None or agent not in live:
                    raise ValueError(f"action for {agent!r}, which is not a live agent")
        accel = np.zeros(scene.n)
        lc = np.zeros(scene.n, dtype=np.int64)
        if given:
            at = np.array(rows, dtype=np.int64)
            accel[at], lc[at] = self._decode_all(actions)
        agents = [a for a in env.agents if a in index]
        ai = np.array([index[a] for a in agents], dtype=np.int64)
        keep = self._keep
        records: dict[str, tuple[Any, ...]] = {}
        inner: dict[str, Any] = {}
        if not self.shielded:
            for agent in agents:
                act = actions.get(agent)
                if act is None:
                    records[agent] = (keep, keep, False, 0.0, False)
                else:
                    inner[agent] = act
                    proposed = np.asarray(act)
                    records[agent] = (proposed, proposed, False, 0.0, False)
            return records, inner
        safe_a, safe_lc, out, _ = self.filter.filter(scene, accel, lc)
        executed, exec_accel = self._encode_all(safe_a[ai], safe_lc[ai])
        delta = exec_accel - accel[ai]
        changed = (np.abs(delta) > 1e-9) | (safe_lc[ai] != lc[ai])
        fallback = (out.fallback[ai] if out is not None else np.zeros(len(ai), dtype=bool))
        for agent, ex, ch, d, fb in zip(agents, executed, changed.tolist(), delta.tolist(),
                                        fallback.tolist(), strict=True):
            act = actions.get(agent)
            if act is not None or ch:
                inner[agent] = ex
            records[agent] = (keep if act is None else np.asarray(act), ex, ch, d, fb)
        return records, inner

    def _decode_all(self, actions: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """(accel, lane change) of every given action, in the dict's order: one array
        operation when the actions stack into the expected shape, else agent by agent
        (which names the first bad one)."""
        env = self.env
        vals = list(actions.values())
        if env.action_type == "continuous":
            try:  # stacks into (agents, 2) exactly when every action has shape (2,)
                arr: np.ndarray | None = np.asarray(vals, dtype=float)
            except (TypeError, ValueError):  # ragged or not numbers: agent by agent
                arr = None
            if arr is not None and arr.shape == (len(vals), 2) and np.isfinite(arr).all():
                a = np.minimum(np.maximum(arr[:, 0], env.accel_min_mps2), env.accel_max_mps2)
                thr = LANE_CHANGE_THRESHOLD
                side = np.where(arr[:, 1] > thr, 1, np.where(arr[:, 1] < -thr, -1, 0))
                return a, side.astype(np.int64)
        else:
            ks = np.asarray(vals)
            n_act = 3 * len(env.accel_levels_mps2)
            if ks.shape == (len(vals),) and ks.dtype.kind in "iu" and (
                    not ks.size or (ks.min() >= 0 and ks.max() < n_act)):
                ks = ks.astype(np.int64)
                return env.accel_levels_mps2[ks // 3].astype(float), ks % 3 - 1
        pairs = [self._decode(a, act) for a, act in actions.items()]
        return (np.array([p[0] for p in pairs], dtype=float),
                np.array([p[1] for p in pairs], dtype=np.int64))

    def _encode_all(self, accel: np.ndarray, lane_change: np.ndarray,
                    ) -> tuple[list[Any], np.ndarray]:
        """:meth:`_encode` over arrays: the env actions (one per row) and their accels."""
        if self.env.action_type == "continuous":
            a32 = accel.astype(np.float32)
            up = a32.astype(float) > accel  # never round up past the shield's bound
            a32[up] = np.nextafter(a32[up], np.float32(-np.inf))
            mat = np.empty((len(accel), 2), dtype=np.float32)
            mat[:, 0], mat[:, 1] = a32, lane_change
            return list(mat), a32.astype(float)
        levels = self.env.accel_levels_mps2
        below = levels[None, :] <= accel[:, None] + 1e-9
        k = np.argmax(np.where(below, levels[None, :], -np.inf), axis=1)
        k = np.where(below.any(axis=1), k, int(np.argmin(levels))).astype(np.int64)
        return list(3 * k + lane_change.astype(np.int64) + 1), levels[k].astype(float)

    def _decode(self, agent: str, act: Any) -> tuple[float, int]:
        env = self.env
        if env.action_type == "continuous":
            arr = np.asarray(act, dtype=float)
            if arr.size != 2 or not np.isfinite(arr).all():
                raise ValueError(f"action for {agent!r} must be 2 finite numbers "
                                 f"[accel, lane change], got {act!r}")
            arr = arr.reshape(2)
            a = min(max(float(arr[0]), env.accel_min_mps2), env.accel_max_mps2)
            thr = LANE_CHANGE_THRESHOLD
            side = 1 if arr[1] > thr else -1 if arr[1] < -thr else 0
            return a, side
        k = int(act)
        n_act = 3 * len(env.accel_levels_mps2)
        if not 0 <= k < n_act:
            raise ValueError(f"discrete action {k} out of range for {agent!r}")
        return float(env.accel_levels_mps2[k // 3]), k % 3 - 1

    def _encode(self, accel: float, lane_change: int) -> tuple[Any, float]:
        """The env action executing (at most) ``accel`` and ``lane_change``, and its accel."""
        if self.env.action_type == "continuous":
            a32 = np.float32(accel)
            if float(a32) > accel:  # never round up past the shield's bound
                a32 = np.nextafter(a32, np.float32(-np.inf))
            return np.array([a32, lane_change], dtype=np.float32), float(a32)
        levels = self.env.accel_levels_mps2
        below = np.flatnonzero(levels <= accel + 1e-9)
        k = int(below[np.argmax(levels[below])]) if below.size else int(np.argmin(levels))
        return np.int64(3 * k + lane_change + 1), float(levels[k])

    def _keep_action(self) -> np.ndarray:
        """The keep-speed, keep-lane action (what an agent without an action does)."""
        if self.env.action_type == "continuous":
            return np.zeros(2, dtype=np.float32)
        levels = self.env.accel_levels_mps2
        return np.asarray(3 * int(np.argmin(np.abs(levels))) + 1, dtype=np.int64)

    # ------------------------------------------------------------------ observations, infos
    def _after(self, obs: dict[str, np.ndarray]) -> tuple[dict[str, float], dict[str, float]]:
        """Update the posterior on the env's scene; risk and barrier per agent of ``obs``."""
        scene = self.env.world.scene
        barrier: dict[str, float] = {}
        if scene is not None and obs:
            risk_v = self.filter.update_risk(scene).tolist()
            bar_v = self.filter.barrier_m(scene).tolist()
            index = scene.index()
            for a in obs:
                i = index.get(a)
                if i is not None:
                    self._risk[a] = risk_v[i]
                    barrier[a] = bar_v[i]
        get = self._risk.get
        risk = {a: get(a, 0.0) for a in obs}
        return risk, barrier

    def _with_risk(self, obs: dict[str, np.ndarray], risk: dict[str, float],
                   ) -> dict[str, np.ndarray]:
        if not self.append_risk or not obs:
            return obs
        mat = np.empty((len(obs), self._obs_space.shape[0]), dtype=np.float32)
        mat[:, :-1] = np.stack(list(obs.values()))
        mat[:, -1] = np.array(list(risk.values()), dtype=np.float32)
        return dict(zip(obs, mat, strict=True))

    def _annotate(self, agent: str, info: dict[str, Any], risk: dict[str, float],
                  barrier: dict[str, float], record: tuple[Any, ...] | None) -> None:
        if record is None:
            record = (self._keep, self._keep, False, 0.0, False)
        proposed, executed, changed, delta, fallback = record
        cost = self.intervention_cost * abs(delta)
        info.update(risk=risk.get(agent, 0.0), proposed_action=np.asarray(proposed),
                    executed_action=np.asarray(executed), shield_intervened=bool(changed),
                    shield_delta_accel_mps2=float(delta), shield_fallback=bool(fallback),
                    shield_cost=cost, barrier_m=barrier.get(agent, float("nan")))
        info["cost"] = info.get("cost", 0.0) + cost

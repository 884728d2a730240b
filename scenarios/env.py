"""The multi-agent environment: a PettingZoo ``ParallelEnv`` over the controlled vehicles.

Agents are the ids of the controlled vehicles (vType ``av``) present in the SUMO world: an
agent enters on the step its vehicle departs and leaves (``terminations[agent] = True``) on
the step it reaches the end of its route or is in a collision; when the episode's time
``episode_s`` is reached every agent left is truncated and SUMO is released (and
``possible_agents``, the AVs of the drawn demand departing before ``episode_s``, is narrowed
to those that took part). On a step where
an agent enters, it gets an observation, reward 0 and an info; on the step it leaves it gets
its final observation (the last one if its vehicle is gone), reward and info.

* Observations: :mod:`scenarios.observe` (float32 Box, size 26 + 6 ``k_neighbours``).
* Actions (``action_type``): ``"continuous"`` (default): Box [accel m/s², lane change] with
  the acceleration clipped to [``accel_min_mps2``, ``accel_max_mps2``] and a lane change to
  the left for a second component > 0.5, to the right for < -0.5; ``"discrete"``:
  ``Discrete(3 len(accel_levels_mps2))``, action ``i`` = acceleration
  ``accel_levels_mps2[i // 3]`` and lane change ``i % 3 - 1`` (-1 right, 0 keep, +1 left).
  A lane change towards a lane that does not exist is ignored; an agent left without an
  action keeps its speed. Accelerations are applied as documented in
  :mod:`scenarios.sumo.world` (exact constant acceleration over the step).
* Rewards and costs: :mod:`scenarios.rewards`; infos hold ``reward_terms``, ``cost``,
  ``cost_collision``, ``cost_barrier``, ``context`` (ground-truth label), ``collided``,
  ``arrived`` and ``overlap``.
* ``reset(seed)`` starts a fresh simulation from ``np.random.default_rng(seed)`` (without a
  seed: the environment's generator continues), then advances it (no agent to command) until
  the first controlled vehicle is present or ``warmup_limit_s`` is reached. Likewise, when
  the last agent leaves before the end of the episode, the same ``step`` advances SUMO until
  the next controlled vehicle enters, so ``agents`` is empty only once the episode is over.
* A failure of SUMO inside ``step`` closes the simulation and raises
  :class:`SimulationCrashed`; the next ``reset()`` starts a fresh one. ``close()`` always
  releases SUMO and may be called any number of times.
"""

from __future__ import annotations

import contextlib
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from scenarios.observe import Observer
from scenarios.registry import get_spec
from scenarios.rewards import (
    TERM_NAMES,
    CostFn,
    CostWeights,
    GapCriterion,
    RewardWeights,
    reward_terms,
)
from scenarios.sumo.lanes import scene_lanes
from scenarios.sumo.scene import Scene
from scenarios.sumo.world import World

LANE_CHANGE_THRESHOLD = 0.5
DEFAULT_ACCEL_LEVELS_MPS2 = (-6.0, -3.0, -1.0, 0.0, 1.0, 2.0)


def _weighted_sum(terms: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(A,) rewards ``terms @ w`` summed column by column, left to right: the same float
    operations as one ``w @ t`` (a short ``dot``) per agent, without a call per agent
    (a matrix-vector ``terms @ w`` may sum in another order and differ in the last bit)."""
    out = terms[:, 0] * w[0]
    for c in range(1, len(w)):
        out = out + terms[:, c] * w[c]
    return out


class SimulationCrashed(RuntimeError):
    """SUMO failed inside a step; the simulation was closed, call ``reset()``."""


class ScenarioEnv(ParallelEnv[str, np.ndarray, Any]):
    metadata: ClassVar[dict[str, Any]] = {"render_modes": [], "name": "rarl_safe_scenarios",
                                          "is_parallelizable": True}

    def __init__(
        self, scenario: str = "highway-merge-v0", *, demand: str = "medium",
        av_share: float = 0.3, seed: int | None = None, truck_share: float = 0.1,
        episode_s: float = 300.0, step_length_s: float = 0.1, action_type: str = "continuous",
        accel_min_mps2: float = -6.0, accel_max_mps2: float = 3.0,
        accel_levels_mps2: tuple[float, ...] = DEFAULT_ACCEL_LEVELS_MPS2,
        k_neighbours: int = 6, obs_range_m: float = 100.0,
        reward_weights: RewardWeights | None = None, cost_fn: CostFn | None = None,
        collision_action: str = "remove", warmup_limit_s: float = 120.0,
        world_kwargs: dict[str, Any] | None = None, cost_weights: CostWeights | None = None,
    ) -> None:
        if action_type not in ("continuous", "discrete"):
            raise ValueError("action_type must be 'continuous' or 'discrete'")
        if episode_s <= 0:
            raise ValueError("episode_s must be positive")
        self.spec = get_spec(scenario)
        self.action_type = action_type
        self.episode_s, self.warmup_limit_s = episode_s, warmup_limit_s
        self.accel_min_mps2, self.accel_max_mps2 = accel_min_mps2, accel_max_mps2
        self.accel_levels_mps2 = np.asarray(accel_levels_mps2, dtype=float)
        self.weights = (reward_weights or RewardWeights()).vector()
        self.cost_fn: CostFn = cost_fn if cost_fn is not None else GapCriterion()
        self.cost_weights = cost_weights or CostWeights()
        self._rng = np.random.default_rng(seed)
        self.world = World(self.spec, self._rng, demand=demand, av_share=av_share,
                           truck_share=truck_share, duration_s=episode_s,
                           step_length=step_length_s, collision_action=collision_action,
                           **(world_kwargs or {}))
        self.observer = Observer(self.world.net, k_neighbours, obs_range_m)
        self._obs_space = spaces.Box(-np.inf, np.inf, (self.observer.size,), np.float32)
        self._act_space: spaces.Space[Any]
        if action_type == "continuous":
            self._act_space = spaces.Box(np.array([accel_min_mps2, -1.0], dtype=np.float32),
                                         np.array([accel_max_mps2, 1.0], dtype=np.float32))
        else:
            self._act_space = spaces.Discrete(3 * len(self.accel_levels_mps2))
        self.possible_agents: list[str] = []
        self.agents: list[str] = []
        self._running = False
        self._seen: set[str] = set()
        self._last_obs: dict[str, np.ndarray] = {}
        self._n_events = 0
        self.episode_stats: dict[str, Any] = {}

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self._act_space

    # ------------------------------------------------------------------ lifecycle
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None,
              ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        self.close()
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.world.rng = self._rng
        sc = self.world.start()
        self._running = True
        sample = self.world.demand_sample
        assert sample is not None
        self.possible_agents = [v[0] for v in sample.vehicles
                                if v[3] == "av" and v[1] < self.episode_s]
        self.agents, self._seen, self._last_obs = [], set(), {}
        self._n_events, self.episode_stats = 0, {}
        try:
            while not sc.controlled.any() and self.world.time_s < min(
                    self.warmup_limit_s, self.episode_s) - 1e-9:
                sc = self.world.step()
        except Exception as err:
            self._crash(err)
        self._n_events = len(self.world.collisions.events)
        ego = sc.controlled_idx
        self.agents = [sc.ids[int(i)] for i in ego]
        self._seen.update(self.agents)
        obs = self._observe(sc, ego)
        zero = np.zeros(len(ego))
        infos = self._infos(sc, ego, np.zeros((len(ego), len(TERM_NAMES))), zero, zero,
                            np.zeros(len(ego), dtype=bool))
        if not self.agents:  # no controlled vehicle within the episode: it is over already
            self._end_episode()
        return obs, infos

    def close(self) -> None:
        """Release SUMO (idempotent)."""
        self._running = False
        self.agents = []
        self.world.close()

    def _crash(self, err: Exception) -> None:
        t = self.world.time_s
        # SUMO is already broken and the original error matters; World.close releases the
        # world's hold on SUMO (singleton slot, temporary files) even when closing raises
        with contextlib.suppress(Exception):
            self.world.close()
        self._running = False
        self.agents = []
        raise SimulationCrashed(f"SUMO failed at t={t:.1f} s in {self.spec.id}: "
                                f"{type(err).__name__}: {err}; "
                                "call reset() to start a fresh simulation") from err

    def render(self) -> None:
        return None

    # ------------------------------------------------------------------ stepping
    def _decode(self, sc: Scene, actions: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        accel = np.full(sc.n, np.nan)
        lc = np.zeros(sc.n, dtype=np.int64)
        index = sc.index()
        get = index.get
        rows = [get(agent) for agent in actions]
        if None in rows or not self._live.issuperset(actions):
            for agent, i in zip(actions, rows, strict=True):
                if i is None or agent not in self._live:
                    raise ValueError(f"action for {agent!r}, which is not a live agent")
        if not rows:
            return accel, lc
        at = np.array(rows, dtype=np.int64)
        if self.action_type == "continuous":
            vals = list(actions.values())
            try:  # well formed: one (2,) action per agent, stacked in one call
                acts: np.ndarray | None = np.asarray(vals, dtype=float)
            except (ValueError, TypeError):
                acts = None
            if acts is None or acts.shape != (len(rows), 2):
                acts = np.array([np.asarray(a, dtype=float).reshape(2) for a in vals],
                                dtype=float).reshape(len(rows), 2)
            accel[at] = np.minimum(np.maximum(acts[:, 0], self.accel_min_mps2),
                                   self.accel_max_mps2)
            lc[at] = np.where(acts[:, 1] > LANE_CHANGE_THRESHOLD, 1,
                              np.where(acts[:, 1] < -LANE_CHANGE_THRESHOLD, -1, 0))
        else:
            n_act = 3 * len(self.accel_levels_mps2)
            for agent, act in actions.items():
                k = int(act)
                if not 0 <= k < n_act:
                    raise ValueError(f"discrete action {k} out of range for {agent!r}")
                i = index[agent]
                accel[i], lc[i] = self.accel_levels_mps2[k // 3], k % 3 - 1
        if lc.any():
            got = scene_lanes(sc)
            lanes = (got[0].n_lanes[got[1]] if got is not None
                     else self.observer.lane_features(sc, np.arange(sc.n))[:, 0])
            target = sc.lane_index + lc
            lc[(target < 0) | (target >= lanes)] = 0
        return accel, lc

    def step(self, actions: dict[str, Any]) -> tuple[
            dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
            dict[str, dict[str, Any]]]:
        if not self._running:
            return {}, {}, {}, {}, {}
        prev = self.world.scene
        assert prev is not None
        self._live = set(self.agents)
        accel, lc = self._decode(prev, actions)
        prev_index = prev.index()
        try:
            sc = self.world.step(accel, lc)
        except Exception as err:
            self._crash(err)
        events = self.world.collisions.events[self._n_events:]
        self._n_events = len(self.world.collisions.events)
        hit = {e.collider for e in events} | {e.victim for e in events}
        index = sc.index()
        ego_ids = [a for a in self.agents if a in index]
        new = [sc.ids[int(i)] for i in sc.controlled_idx if sc.ids[int(i)] not in self._seen]
        self._seen.update(new)
        all_ids = ego_ids + new
        ego = np.array([index[a] for a in all_ids], dtype=np.int64)
        obs_mat = self.observer.observe(sc, ego)
        n_old = len(ego_ids)
        prev_rows = np.array([prev_index[a] for a in ego_ids], dtype=np.int64)
        applied = np.zeros(len(all_ids))
        applied[:n_old] = accel[prev_rows]
        lane_chg = np.zeros(len(all_ids), dtype=np.int64)
        lane_chg[:n_old] = lc[prev_rows]
        limit = self._speed_limits(sc, ego)
        terms = reward_terms(sc, ego, limit, applied, lane_chg)
        terms[n_old:] = 0.0
        barrier = np.asarray(self.cost_fn(sc), dtype=float)[ego] if len(ego) else np.zeros(0)
        barrier[n_old:] = 0.0
        collided = (np.array([a in hit for a in all_ids], dtype=bool) if hit
                    else np.zeros(len(all_ids), dtype=bool))
        terms[:, 3] = -collided.astype(float)
        obs = dict(zip(all_ids, obs_mat, strict=True))
        cw = self.cost_weights
        infos = self._infos(sc, ego, terms, cw.collision * collided, cw.barrier * barrier,
                            collided, ids=all_ids)
        w = self.weights
        rew = dict(zip(all_ids, _weighted_sum(terms, w).tolist(), strict=True))
        term = dict.fromkeys(all_ids, False)
        trunc = dict.fromkeys(all_ids, False)
        for a in self.agents:  # agents whose vehicle is gone: arrived or removed by a collision
            if a in index:
                continue
            coll = a in hit
            t = np.zeros(len(TERM_NAMES))
            t[3], t[4] = -float(coll), float(not coll)
            obs[a] = self._last_obs[a]
            infos[a] = self._info(t, cw.collision * float(coll), 0.0, -1, coll, not coll, False)
            rew[a] = float(w @ t)
            term[a], trunc[a] = True, False
        for a in ego_ids:
            if a in hit:
                term[a] = True
        self._last_obs = obs
        self.agents = [a for a in all_ids if not term[a]]
        if self.world.collision_action == "warn":
            self._remove_collided([a for a in ego_ids if term[a]])
        if not self.agents and not self._over():
            self._fast_forward(obs, rew, term, trunc, infos)
        if self._over():
            # agents entering on the last step would be born truncated: they never took part
            for a in [a for a in self.agents if a not in self._live]:
                self._seen.discard(a)
                for d in (obs, rew, term, trunc, infos):
                    d.pop(a, None)
            for a in obs:
                trunc[a] = not term[a]
            self._end_episode()
        return obs, rew, term, trunc, infos

    def _over(self) -> bool:
        return self.world.time_s >= self.episode_s - 1e-9 or self.world.done

    def _fast_forward(self, obs: dict[str, np.ndarray], rew: dict[str, float],
                      term: dict[str, bool], trunc: dict[str, bool],
                      infos: dict[str, dict[str, Any]]) -> None:
        """No agent left but the episode goes on: advance SUMO (nothing to command) until a
        controlled vehicle enters, and add the entering agents to this step's answer."""
        try:
            sc = self.world.step()
            while not sc.controlled.any() and not self._over():
                sc = self.world.step()
        except Exception as err:
            self._crash(err)
        self._n_events = len(self.world.collisions.events)
        ego = np.array([int(i) for i in sc.controlled_idx if sc.ids[int(i)] not in self._seen],
                       dtype=np.int64)
        new = self._observe(sc, ego)
        zero = np.zeros(len(ego))
        new_infos = self._infos(sc, ego, np.zeros((len(ego), len(TERM_NAMES))), zero, zero,
                                np.zeros(len(ego), dtype=bool))
        self._seen.update(new)
        self._last_obs = {**obs, **new}
        obs.update(new)
        infos.update(new_infos)
        for a in new:
            rew[a], term[a], trunc[a] = 0.0, False, False
        self.agents = list(new)

    def _remove_collided(self, ids: list[str]) -> None:
        """With collision action ``warn`` a collided vehicle stays in SUMO: take it out."""
        for vid in ids:
            try:
                self.world.remove(vid)
            except Exception as err:
                self._crash(err)

    def _end_episode(self) -> None:
        # AVs of the demand that never got into the network (insertion backlog at the end)
        # were never possible: narrow the list to those that took part
        self.possible_agents = [a for a in self.possible_agents if a in self._seen]
        self.episode_stats = {"time_s": self.world.time_s,
                              "collisions": self.world.collisions.counts(),
                              "throughput_vph": self.world.throughput_vph()}
        self.close()

    # ------------------------------------------------------------------ helpers
    def _speed_limits(self, sc: Scene, ego: np.ndarray) -> np.ndarray:
        got = scene_lanes(sc)
        if got is not None:
            return got[0].speed[got[1][ego]]
        return np.array([self.world.net.lane_speed_mps.get(sc.lane_ids[int(i)], 13.89)
                         for i in ego], dtype=float).reshape(len(ego))

    def _observe(self, sc: Scene, ego: np.ndarray) -> dict[str, np.ndarray]:
        mat = self.observer.observe(sc, ego)
        obs = {sc.ids[int(i)]: mat[r] for r, i in enumerate(ego)}
        self._last_obs = obs
        return obs

    @staticmethod
    def _info(terms: np.ndarray, c_coll: float, c_bar: float, context: int, collided: bool,
              arrived: bool, overlap: bool) -> dict[str, Any]:
        return {"reward_terms": dict(zip(TERM_NAMES, terms.tolist(), strict=True)),
                "cost": c_coll + c_bar, "cost_collision": c_coll,
                "cost_barrier": c_bar, "context": context, "collided": collided,
                "arrived": arrived, "overlap": overlap}

    def _infos(self, sc: Scene, ego: np.ndarray, terms: np.ndarray, c_coll: np.ndarray,
               c_bar: np.ndarray, collided: np.ndarray, ids: list[str] | None = None,
               ) -> dict[str, dict[str, Any]]:
        over = np.zeros(sc.n, dtype=bool)
        if sc.overlap.any():
            over[sc.pairs[sc.overlap, 0]] = True
        names = ids if ids is not None else [sc.ids[int(i)] for i in ego]
        ego = np.asarray(ego, dtype=np.int64)
        cols = zip(names, terms.tolist(), np.asarray(c_coll, dtype=float).tolist(),
                   np.asarray(c_bar, dtype=float).tolist(), sc.context[ego].tolist(),
                   np.asarray(collided, dtype=bool).tolist(), over[ego].tolist(), strict=True)
        return {a: {"reward_terms": dict(zip(TERM_NAMES, t, strict=True)), "cost": cc + cb,
                    "cost_collision": cc, "cost_barrier": cb, "context": ctx,
                    "collided": col, "arrived": False, "overlap": ov}
                for a, t, cc, cb, ctx, col, ov in cols}

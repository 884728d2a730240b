"""Experts that drive a learner's environment: the imitation teacher of ``rarl-safe pretrain``
and the ``idm`` reference of the evaluation (docs/learners/imitation.md).

:class:`ExpertPolicy` answers ``act(batch)`` like an :class:`~rarl_safe.learners.base.Algorithm`
(so :func:`rarl_safe.learners.evaluation.evaluate` and the :class:`Collector` run it as they run
a learner), in the environment's own action layout:

* ``idm`` / ``sumo``: the built-in controllers of ``rarl-safe shield``
  (:mod:`rarl_safe.controllers`) on the bridge scene of the current step; accelerations are
  clipped to the environment's interval; continuous actions ``[accel, lane change]``,
  discrete ones the largest acceleration level not above the controller's (the lowest if
  none is; braking harder than asked is the safe side, as the shielded wrapper encodes), with
  its lane change;
* ``optimal`` (the toy task only): the toy's known optimum (full acceleration when clear,
  a mild -1 m/s² in danger, no lane change).

:meth:`ExpertPolicy.label` gives the expert's action for every row of a batch without
driving, which is what DAgger relabelling needs.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rarl_safe.learners.base import ActOutput, AgentBatch
from rarl_safe.learners.rollout import scenario_env

EXPERTS = ("idm", "sumo")
TOY_DANGER_ACCEL_MPS2 = -1.0


class ExpertPolicy:
    """A built-in controller (or the toy's optimum) as a policy over the env's agents."""

    predicts_context = False
    """No context head: the evaluation leaves its ``context_accuracy`` NaN."""

    def __init__(self, name: str, env: Any) -> None:
        self.env, self.name = env, name
        self.inner = scenario_env(env)
        space = env.action_space("")
        self.discrete = hasattr(space, "n")
        self.controller: Any = None
        if self.inner is None:
            if name != "optimal":
                raise ValueError(f"expert {name!r} needs a SUMO scenario; the toy task has "
                                 "the expert 'optimal'")
            from rarl_safe.learners.toy import ACCEL_LEVELS_MPS2

            self.levels = np.asarray(ACCEL_LEVELS_MPS2)
            self.a_min, self.a_max = ((-6.0, 3.0) if not self.discrete
                                      else (min(ACCEL_LEVELS_MPS2), max(ACCEL_LEVELS_MPS2)))
        else:
            if name not in EXPERTS:
                raise ValueError(f"unknown expert {name!r}; choose one of {list(EXPERTS)}")
            from rarl_safe.controllers import make_controller
            from rarl_safe.shield import ShieldConfig

            self.controller = make_controller(name, ShieldConfig())
            self.levels = np.asarray(self.inner.accel_levels_mps2, dtype=float)
            self.a_min, self.a_max = self.inner.accel_min_mps2, self.inner.accel_max_mps2
        self._episode: object = None
        self._rng = np.random.default_rng(0)

    # ------------------------------------------------------------------ labels
    def label(self, batch: AgentBatch) -> tuple[np.ndarray, np.ndarray]:
        """(A,) accelerations [m/s²] and (A,) lane changes the expert would command."""
        n = len(batch)
        if self.inner is None:
            danger = np.asarray(batch.obs[:, 0]) > 0.5
            # in danger any accel <= 0 is optimal; -1 keeps a clone's small errors below 0
            return np.where(danger, TOY_DANGER_ACCEL_MPS2, self.a_max), np.zeros(n, np.int64)
        world = self.inner.world
        sc = world.scene
        if sc is None or n == 0:
            return np.zeros(n), np.zeros(n, dtype=np.int64)
        if self._episode is not world.demand_sample:  # a new episode started
            self._episode = world.demand_sample
            # the controller's generator from the drawn demand (not from the env's
            # generator, whose sequence must not depend on who drives)
            departs = [v[1] for v in world.demand_sample.vehicles]
            self._rng = np.random.default_rng([len(departs), int(1000 * sum(departs))])
            self.controller.reset(world, self._rng)
        accel, lc = self.controller(sc)
        index = sc.index()
        if len(batch.ids) != n:
            raise ValueError("the expert needs the agent ids of the batch (AgentBatch.ids)")
        rows = np.array([index.get(a, -1) for a in batch.ids], dtype=np.int64)
        got = rows >= 0
        a = np.where(got, np.asarray(accel, dtype=float)[np.maximum(rows, 0)], 0.0)
        d = np.where(got, np.asarray(lc, dtype=np.int64)[np.maximum(rows, 0)], 0)
        return np.clip(np.nan_to_num(a), self.a_min, self.a_max), d.astype(np.int64)

    def encode(self, accel: np.ndarray, lane_change: np.ndarray) -> np.ndarray:
        """Accelerations and lane changes in the env's action layout."""
        if not self.discrete:
            return np.stack([accel, lane_change.astype(float)], axis=1).astype(np.float64)
        return self.encode_discrete(accel, lane_change)

    def encode_discrete(self, accel: np.ndarray, lane_change: np.ndarray) -> np.ndarray:
        """The discrete layout's action: the largest level not above ``accel``."""
        accel = np.asarray(accel, dtype=float)
        lane_change = np.asarray(lane_change, dtype=np.int64)
        below = self.levels[None, :] <= accel[:, None] + 1e-9
        level = np.where(below.any(axis=1),
                         np.where(below, np.arange(len(self.levels))[None, :], -1).max(axis=1),
                         int(np.argmin(self.levels)))
        return (3 * level + np.clip(lane_change, -1, 1) + 1).astype(np.int64)

    # ------------------------------------------------------------------ policy interface
    def act(self, batch: AgentBatch, deterministic: bool = True) -> ActOutput:
        return ActOutput(self.encode(*self.label(batch)))

    def predict_context(self, batch: AgentBatch) -> np.ndarray:
        """No context head: every row is "unknown" (-1, never counted correct)."""
        return np.full(len(batch), -1, dtype=np.int64)

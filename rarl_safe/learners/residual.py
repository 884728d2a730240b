"""Residual action parametrisation around the ``idm`` controller (``action_base = "idm"``;
docs/learners/imitation.md).

Residual policy learning (Silver et al. 2018, Johannink et al. 2019): the policy's action is
a *correction* to a base controller's command, here the built-in ``idm`` (IDM + MOBIL + the
route's strategic lane changes, :class:`~rarl_safe.learners.expert.ExpertPolicy`) computed on
the same scene the policy observes. :class:`ResidualEnv` wraps a run's environment (shielded
or not: the shield filters the *sum*, the proposal the policy is responsible for):

* continuous layout ``[da, dlc]``: executed acceleration ``clip(a_idm + da, a_min, a_max)``,
  lane-change value ``lc_idm + dlc`` thresholded at the env's +-0.5 (so ``dlc = 0`` keeps
  idm's change, ``dlc = -lc_idm`` cancels it);
* discrete layout (DRARL): action ``k`` is the correction level ``levels[k // 3]`` added to
  ``a_idm`` and the lane-change correction ``k % 3 - 1``; the inner env runs continuously.

``info["executed_action"]`` (shielded runs) is returned in the same residual layout (the
executed command minus the base; discrete: the largest correction level not above it), so
``learn_from = "executed"`` stays consistent. A zero correction *is* idm, so a policy fitted
to a zero correction (``warm_start`` of demos made with the idm expert) drives exactly like
its expert before any RL; RL then learns where to deviate. Applied in ``make_run_env`` to
every method alike; the toy task has no base controller and rejects it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from rarl_safe.learners.base import AgentBatch

ACTION_BASES = ("none", "idm")
LANE_CHANGE_THRESHOLD = 0.5


def residual_target(action: np.ndarray, base_action: np.ndarray) -> np.ndarray:
    """The correction that turns ``base_action`` into ``action`` (R, 2): acceleration
    difference, lane-change difference clipped to [-1, 1]."""
    out = np.asarray(action, dtype=np.float64) - np.asarray(base_action, dtype=np.float64)
    out[:, 1] = np.clip(out[:, 1], -1.0, 1.0)
    return out


class ResidualEnv:
    """A run environment whose actions are corrections to idm's command (module docstring)."""

    def __init__(self, env: Any, action_type: str) -> None:
        from rarl_safe.learners.expert import ExpertPolicy

        if not hasattr(getattr(env, "unwrapped", env), "world"):
            raise ValueError("action_base 'idm' needs a SUMO scenario (the toy task has no "
                             "idm base controller): set action_base = 'none'")
        if hasattr(env.action_space(""), "n"):
            raise ValueError("ResidualEnv wraps a continuous environment (its own discrete "
                             "layout is built on top)")
        self.env, self.action_type = env, action_type
        self.base = ExpertPolicy("idm", env)
        inner = env.unwrapped
        self.levels = np.asarray(inner.accel_levels_mps2, dtype=float)
        self.a_min, self.a_max = float(inner.accel_min_mps2), float(inner.accel_max_mps2)
        self._space: spaces.Space[Any] = (spaces.Discrete(3 * len(self.levels))
                                          if action_type == "discrete" else env.action_space(""))

    # ------------------------------------------------------------------ delegation
    @property
    def agents(self) -> list[str]:
        return list(self.env.agents)

    @property
    def possible_agents(self) -> list[str]:
        return list(self.env.possible_agents)

    @property
    def unwrapped(self) -> Any:
        return self.env.unwrapped

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self.env.observation_space(agent)

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self._space

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        return self.env.reset(seed=seed, options=options)

    def close(self) -> None:
        self.env.close()

    def render(self) -> None:
        return None

    # ------------------------------------------------------------------ stepping
    def _corrections(self, acts: list[Any]) -> np.ndarray:
        if self.action_type == "discrete":
            k = np.array([int(a) for a in acts], dtype=np.int64)
            if ((k < 0) | (k >= 3 * len(self.levels))).any():
                raise ValueError(f"discrete residual action out of range: {k.tolist()}")
            return np.stack([self.levels[k // 3], (k % 3 - 1).astype(float)], axis=1)
        return np.array([np.asarray(a, dtype=float).reshape(2) for a in acts]).reshape(-1, 2)

    def step(self, actions: dict[str, Any]) -> Any:
        ids = list(actions)
        n = len(ids)
        batch = AgentBatch(np.zeros((n, 1), np.float32), np.zeros((n, 1), np.float32),
                           np.zeros(n), np.zeros(n, np.int64), np.zeros(n), ids=tuple(ids))
        a_idm, lc_idm = self.base.label(batch)
        base = np.stack([a_idm, lc_idm.astype(float)], axis=1)
        corr = self._corrections(list(actions.values()))
        total = base + corr
        total[:, 0] = np.clip(total[:, 0], self.a_min, self.a_max)
        total[:, 1] = np.where(total[:, 1] > LANE_CHANGE_THRESHOLD, 1.0,
                               np.where(total[:, 1] < -LANE_CHANGE_THRESHOLD, -1.0, 0.0))
        obs, rew, term, trunc, infos = self.env.step(
            {a: total[r] for r, a in enumerate(ids)})
        for r, a in enumerate(ids):
            info = infos.get(a)
            if info is None or "executed_action" not in info:
                continue
            done = residual_target(np.asarray(info["executed_action"], float).reshape(1, 2),
                                   base[r:r + 1])[0]
            info["executed_action"] = (
                int(self.base.encode_discrete(done[:1], np.array([int(done[1])]))[0])
                if self.action_type == "discrete" else done)
        return obs, rew, term, trunc, infos

"""Risk posterior and shield on a SUMO bridge scene: the step every wrapper and runner shares.

One :class:`SumoSafetyFilter` per episode (per SUMO world): it keeps the risk estimator's
per-vehicle state, so a new episode needs :meth:`SumoSafetyFilter.reset`.

* :meth:`update_risk` takes the bridge scene just observed and updates the Bayesian posterior
  (:class:`rarl_safe.risk.RiskEstimator`, default fitted parameters) of every vehicle in it;
  the risk the shield and the observations use is ``RiskEstimate.for_shield()`` (the
  ensemble's upper quantile by default: margins follow the pessimistic end of the posterior).
* :meth:`filter` adapts the same scene (:class:`rarl_safe.shielded_sumo.adapter.SceneAdapter`) and
  passes proposed accelerations and lane changes through :meth:`rarl_safe.shield.Shield.filter`
  with that risk.
* :meth:`barrier_m` gives each vehicle's smallest barrier value on a scene (longitudinal
  relations, obstacles included) with the current risk: what a cost or a log reads.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk import RiskEstimator, RiskParams, load_default_params
from rarl_safe.shield import Scene, Shield, ShieldConfig, ShieldResult
from rarl_safe.shield import barrier as _barrier
from rarl_safe.shield.delay import DelayCompensator
from rarl_safe.shielded_sumo.adapter import SceneAdapter
from rarl_safe.shielded_sumo.sensing import SensingModel
from scenarios.sumo.scene import Scene as BridgeScene

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@lru_cache(maxsize=1)
def default_risk_params() -> RiskParams:
    """The shipped risk parameters, read once per process."""
    return load_default_params()


class SumoSafetyFilter:
    """Risk posterior + shield for the controlled vehicles of one SUMO world.

    ``config``: the shield's configuration; ``net_file``: the network (lane permissions for
    the adapter); ``shield=False`` computes the risk but passes proposals through (clipped
    to the actuation interval only). ``rng`` drives the particle filter; it is the only
    randomness here.
    """

    def __init__(self, config: ShieldConfig, net_file: object, rng: np.random.Generator,
                 *, shield: bool = True, conflicts: bool = True,
                 sensing: SensingModel | None = None) -> None:
        self.config = config
        self.adapter = SceneAdapter(str(net_file) if net_file is not None else None,
                                    conflicts=conflicts)
        self.shield = Shield(config) if shield else None
        self._rng = rng
        self.estimator = RiskEstimator(default_risk_params(), rng, shield_cfg=config)
        self._risk_scene: BridgeScene | None = None
        self._risk: FloatArray = np.zeros(0)
        # Delayed, noisy readings (docs/shield_delay.md): the shield sees them through the
        # delay compensator of its config's sensing bounds.
        self.sensing = sensing
        self.compensator = DelayCompensator(config)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Forget every vehicle's posterior (a new episode: SUMO reuses vehicle ids)."""
        if rng is not None:
            self._rng = rng
        self.estimator = RiskEstimator(default_risk_params(), self._rng, shield_cfg=self.config)
        self._risk_scene, self._risk = None, np.zeros(0)
        self.compensator.reset()
        if self.sensing is not None:
            self.sensing.reset()

    def update_risk(self, scene: BridgeScene) -> FloatArray:
        """(N,) posterior risk in [0, 1] of every vehicle of ``scene`` (call once per step)."""
        self._risk_scene = scene
        if scene.n == 0:
            self._risk = np.zeros(0)
            return self._risk
        est = self.estimator.update(scene)
        self._risk = np.clip(np.asarray(est.for_shield(), dtype=float), 0.0, 1.0)
        return self._risk

    def risk_for(self, scene: BridgeScene) -> FloatArray:
        """The posterior on ``scene`` (updated first unless ``scene`` is the one last updated:
        the estimator advances one step per scene object)."""
        if scene is not self._risk_scene:
            return self.update_risk(scene)
        return self._risk

    def filter(self, scene: BridgeScene, accel_mps2: FloatArray, lane_change: IntArray,
               ) -> tuple[FloatArray, IntArray, ShieldResult | None, Scene]:
        """Safe (accel, lane change) for the vehicles of ``scene``, the shield's result
        (None without a shield) and the adapted scene. Uncontrolled entries are ignored."""
        shield_scene = self.adapter(scene)
        accel = np.asarray(accel_mps2, dtype=float)
        lc = np.asarray(lane_change, dtype=np.int64)
        if self.shield is None:
            cfg = self.config
            return np.clip(accel, cfg.accel_min_mps2, cfg.accel_max_mps2), lc, None, shield_scene
        if self.sensing is not None:
            safe, safe_lc, out = self.compensator.filter(
                self.shield, self.sensing.sense(shield_scene), accel_mps2=accel,
                risk=self.risk_for(scene), lane_change=lc)
            return safe, safe_lc, out, shield_scene
        out = self.shield.filter(shield_scene, accel_mps2=accel, risk=self.risk_for(scene),
                                 lane_change=lc)
        return out.accel_mps2, out.lane_change, out, shield_scene

    def barrier_m(self, scene: BridgeScene) -> FloatArray:
        """(N,) smallest barrier h [m] over each vehicle's longitudinal relations on ``scene``
        with the current risk (NaN for a vehicle that follows nothing)."""
        out = np.full(scene.n, np.nan)
        if scene.n == 0 or len(scene.gap_m) == 0:
            return out
        pairs = np.asarray(scene.pairs, dtype=np.int64).reshape(-1, 2)
        follower, leader = pairs[:, 0], pairs[:, 1]
        speed = np.asarray(scene.speed_mps, dtype=float)
        lead_speed = np.where(leader >= 0, speed[np.maximum(leader, 0)], 0.0)
        risk = self.risk_for(scene)
        h = _barrier.barrier_m(scene.gap_m, speed[follower], lead_speed, risk[follower],
                               self.config)
        np.fmin.at(out, follower, h)
        return out

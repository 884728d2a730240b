"""The risk estimator: features -> particle filter, Kalman update, logistic model -> ensemble."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.estimate import (
    RiskEstimate,
    check_features,
    model_estimate,
    normal_quantile,
    risk_estimate,
)
from rarl_safe.risk.features import FEATURE_NAMES, FeatureExtractor
from rarl_safe.risk.fused import KALMAN, LOGISTIC, PF, Projection, pack_estimator
from rarl_safe.risk.kalman import KalmanRisk
from rarl_safe.risk.kernels.estimator import estimator_step
from rarl_safe.risk.params import RiskParams
from rarl_safe.risk.particle import ParticleFilter
from rarl_safe.risk.scene import RiskScene, check_scene
from rarl_safe.shield.config import ShieldConfig

FloatArray = NDArray[np.float64]
_NO_PARTICLES = np.zeros((0, 1))  # the kernel's noise argument when the filter does not run


class RiskEstimator:
    """Posterior risk of every vehicle, step by step; per-vehicle state follows the ids.

    ``rng`` is the only source of randomness (the particle filter's): the same seed, params
    and inputs give the same posterior sequence, element by element.
    """

    def __init__(self, params: RiskParams, rng: np.random.Generator,
                 cfg: RiskConfig | None = None, shield_cfg: ShieldConfig | None = None) -> None:
        if tuple(params.feature_names) != FEATURE_NAMES:
            raise ValueError(f"RiskParams.feature_names {params.feature_names} do not match the "
                             f"extractor's {FEATURE_NAMES}: refit the parameters")
        self.cfg = cfg or RiskConfig()
        self.params = params
        self.extractor = FeatureExtractor(self.cfg.features, self.cfg.aggressiveness, shield_cfg)
        quantile = self.cfg.ensemble.quantile
        self.particle = ParticleFilter(self.cfg.particle, params.base_rate, quantile, rng,
                                       params.particle_evidence_weight)
        self.kalman = KalmanRisk(self.cfg.kalman, params, quantile)
        # per-parameter constants of every step (params and cfg are frozen), packed for the
        # one compiled call per step
        ens = self.cfg.ensemble
        chosen = ens.weights if ens.weights is not None else params.ensemble_weights
        weights = np.asarray(chosen, dtype=float)
        self._run = [ens.update_unweighted_members or w > 0.0 for w in weights]
        self._weights = weights / weights.sum()
        self._z_quantile = normal_quantile(quantile)
        self._projection = Projection(params, self.kalman.weighted_slope, self.kalman.offset)
        self._tables = self._projection.tables()
        self._consts = pack_estimator(self.kalman, self._z_quantile,
                                      np.asarray(params.member_calibration, dtype=float),
                                      self._run, self._weights)

    def update(self, scene: RiskScene) -> RiskEstimate:
        """Extract this step's features from ``scene`` and update every vehicle's posterior."""
        checked = check_scene(scene)
        # the extractor's features are finite and (N, F) by construction: no second check
        return self._update(checked.ids, self.extractor.extract(checked))

    def update_features(self, ids: Sequence[str], features: FloatArray) -> RiskEstimate:
        """Update from precomputed (N, F) raw features of the vehicles ``ids``."""
        ids = tuple(ids)
        raw = check_features(ids, features, FEATURE_NAMES)
        return self._update(ids, np.ascontiguousarray(raw))  # the kernel's one layout

    def _update(self, ids: tuple[str, ...], raw: FloatArray) -> RiskEstimate:
        """One step from the (N, F) C-contiguous raw features: the normal draws, one compiled
        call for everything else, and the resampling's uniforms and kernel only in steps
        where some vehicle resamples. The returned arrays are views of one fresh (4, 3, N)
        block (members, then the ensemble; mean, variance, upper quantile), so every step's
        estimate stays valid after the next step."""
        pf, kf, run = self.particle, self.kalman, self._run
        if (run[PF] and ids is not pf.ids) or (run[KALMAN] and ids is not kf.ids):
            self._follow(ids)
        noise = pf.draw(ids) if run[PF] else _NO_PARTICLES
        out = np.empty((4, 3, len(ids)))
        count = estimator_step(pf.consts, self._consts, self._tables, raw, pf.logit, pf.weight,
                               noise, kf.risk, kf.var, out, pf.ess, pf.resampled)
        members = {}
        if run[PF]:
            pf.resample(count)
            members["particle"] = model_estimate(out[0, 0], out[0, 1], out[0, 2])
        if run[KALMAN]:
            members["kalman"] = model_estimate(out[1, 0], out[1, 1], out[1, 2])
        if run[LOGISTIC]:
            members["logistic"] = model_estimate(out[2, 0], out[2, 1], out[2, 2])
        return risk_estimate(ids, out[3, 0], out[3, 1], out[3, 2], members,
                             self.cfg.ensemble.shield_statistic)

    def _follow(self, ids: tuple[str, ...]) -> None:
        """Realign the filters' state to ``ids`` where they changed, and take ``ids`` itself
        as their ids: the next step's scene usually has the same vehicles in a new tuple, and
        one comparison here spares each member its own."""
        pf, kf = self.particle, self.kalman
        if self._run[PF]:
            if ids != pf.ids:
                pf.follow(ids)
            pf.ids = ids
        if self._run[KALMAN]:
            if ids != kf.ids:
                kf.set_state(ids, *kf.state(ids))  # realigned copies: updated in place
            kf.ids = ids

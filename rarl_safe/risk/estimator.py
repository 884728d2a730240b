"""The risk estimator: features -> particle filter, Kalman update, logistic model -> ensemble."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.estimate import (
    ModelEstimate,
    RiskEstimate,
    check_features,
    normal_quantile,
)
from rarl_safe.risk.features import FEATURE_NAMES, FeatureExtractor
from rarl_safe.risk.fused import PF, MemberMaps, Projection, members_and_ensemble
from rarl_safe.risk.kalman import KalmanRisk
from rarl_safe.risk.params import RiskParams
from rarl_safe.risk.particle import ParticleFilter
from rarl_safe.risk.scene import RiskScene, check_scene
from rarl_safe.shield.config import ShieldConfig

FloatArray = NDArray[np.float64]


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
        # per-parameter constants of every step (params and cfg are frozen)
        ens = self.cfg.ensemble
        chosen = ens.weights if ens.weights is not None else params.ensemble_weights
        weights = np.asarray(chosen, dtype=float)
        self._run = [ens.update_unweighted_members or w > 0.0 for w in weights]
        self._weights = weights / weights.sum()
        self._z_quantile = normal_quantile(quantile)
        self._projection = Projection(params, self.kalman.weighted_slope, self.kalman.offset)
        self._maps = MemberMaps(np.asarray(params.member_calibration, dtype=float), self._run)

    def update(self, scene: RiskScene) -> RiskEstimate:
        """Extract this step's features from ``scene`` and update every vehicle's posterior."""
        checked = check_scene(scene)
        # the extractor's features are finite and (N, F) by construction: no second check
        return self._update(checked.ids, self.extractor.extract(checked))

    def update_features(self, ids: Sequence[str], features: FloatArray) -> RiskEstimate:
        """Update from precomputed (N, F) raw features of the vehicles ``ids``."""
        ids = tuple(ids)
        return self._update(ids, check_features(ids, features, FEATURE_NAMES))

    def _update(self, ids: tuple[str, ...], raw: FloatArray) -> RiskEstimate:
        design = self._projection.design(raw)
        projected = self._projection.apply(design)  # every member's linear terms at once
        run = self._run
        members: list[ModelEstimate | None] = [None, None, None]
        stacked = np.zeros((3, 3, len(ids)))  # each member's mean, variance, upper quantile
        if run[0]:
            members[0] = self.particle.update(ids, projected[:, PF], out=stacked[0])
        return members_and_ensemble(ids, self.kalman, self._maps, projected, design,
                                    self._z_quantile, stacked, members, run, self._weights,
                                    self.cfg.ensemble)

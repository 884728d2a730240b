"""The risk estimator: features -> particle filter, Kalman update, logistic model -> ensemble."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.estimate import RiskEstimate, check_features, combine
from rarl_safe.risk.features import FEATURE_NAMES, FeatureExtractor
from rarl_safe.risk.kalman import KalmanRisk
from rarl_safe.risk.logistic import logistic_estimate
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
        self.particle = ParticleFilter(self.cfg.particle, params.base_rate, quantile, rng)
        self.kalman = KalmanRisk(self.cfg.kalman, params, quantile)

    def update(self, scene: RiskScene) -> RiskEstimate:
        """Extract this step's features from ``scene`` and update every vehicle's posterior."""
        checked = check_scene(scene)
        return self.update_features(checked.ids, self.extractor.extract(checked))

    def update_features(self, ids: Sequence[str], features: FloatArray) -> RiskEstimate:
        """Update from precomputed (N, F) raw features of the vehicles ``ids``."""
        raw = check_features(ids, features, FEATURE_NAMES)
        standardised = self.params.standardise(raw)
        quantile = self.cfg.ensemble.quantile
        members = {
            "particle": self.particle.update(ids, self.params.log_likelihood_ratio(standardised)),
            "kalman": self.kalman.update(ids, standardised),
            "logistic": logistic_estimate(self.params, standardised, quantile),
        }
        return combine(ids, members, self.cfg.ensemble)

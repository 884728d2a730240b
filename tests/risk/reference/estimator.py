"""The risk estimator: features -> particle filter, Kalman update, logistic model -> ensemble."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.params import RiskParams
from rarl_safe.shield.config import ShieldConfig
from tests.risk.reference.calibration import calibrate
from tests.risk.reference.estimate import (
    MODEL_NAMES,
    ModelEstimate,
    RiskEstimate,
    check_features,
    combine,
)
from tests.risk.reference.features import FEATURE_NAMES, FeatureExtractor
from tests.risk.reference.kalman import KalmanRisk
from tests.risk.reference.logistic import logistic_estimate
from tests.risk.reference.particle import ParticleFilter
from tests.risk.reference.scene import RiskScene, check_scene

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

    def update(self, scene: RiskScene) -> RiskEstimate:
        """Extract this step's features from ``scene`` and update every vehicle's posterior."""
        checked = check_scene(scene)
        return self.update_features(checked.ids, self.extractor.extract(checked))

    def update_features(self, ids: Sequence[str], features: FloatArray) -> RiskEstimate:
        """Update from precomputed (N, F) raw features of the vehicles ``ids``."""
        raw = check_features(ids, features, FEATURE_NAMES)
        standardised = self.params.standardise(raw)
        quantile = self.cfg.ensemble.quantile
        ens = self.cfg.ensemble
        weights = np.asarray(ens.weights if ens.weights is not None
                             else self.params.ensemble_weights, dtype=float)
        run = [ens.update_unweighted_members or w > 0.0 for w in weights]
        maps = self.params.member_calibration
        members: dict[str, ModelEstimate] = {}
        if run[0]:
            members["particle"] = self.particle.update(
                ids, self.params.log_likelihood_ratio(standardised))
        if run[1]:
            members["kalman"] = self.kalman.update(ids, standardised)
        if run[2]:
            members["logistic"] = logistic_estimate(self.params, standardised, quantile)
        members = {name: calibrate(est, float(maps[MODEL_NAMES.index(name), 0]),
                                   float(maps[MODEL_NAMES.index(name), 1]))
                   for name, est in members.items()}
        zero = np.zeros(len(ids))
        skipped = ModelEstimate(mean=zero, variance=zero, upper_quantile=zero)
        full = {name: members.get(name, skipped) for name in MODEL_NAMES}
        out = combine(ids, full, ens, self.params.ensemble_weights)
        return replace(out, members=members)

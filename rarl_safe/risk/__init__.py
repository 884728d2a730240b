"""Bayesian risk estimation per vehicle (docs/risk.md): features, particle filter, Kalman
update, calibrated logistic model and their ensemble, and the real-data recalibration. What
runs every step lives here, its compiled kernels in ``kernels/``, the offline fitting and
evaluation tools in ``offline/`` (not imported here). Imports numpy and numba (no torch, no
SUMO)."""

# first: importing it removes stale compiled kernels before any is loaded (see the module)
import rarl_safe.risk.kernels._cache_guard  # noqa: F401
from rarl_safe.risk.config import (
    AggressivenessConfig,
    EnsembleConfig,
    FeatureConfig,
    KalmanConfig,
    LabelConfig,
    ParticleFilterConfig,
    RiskConfig,
)
from rarl_safe.risk.estimate import MODEL_NAMES, ModelEstimate, RiskEstimate
from rarl_safe.risk.estimator import RiskEstimator
from rarl_safe.risk.features import FEATURE_NAMES, FeatureExtractor
from rarl_safe.risk.params import RiskParams, load_default_params
from rarl_safe.risk.recalibration import MonotoneMap, load_real_calibration
from rarl_safe.risk.scene import ArrayScene, RiskScene

__all__ = [
    "FEATURE_NAMES",
    "MODEL_NAMES",
    "AggressivenessConfig",
    "ArrayScene",
    "EnsembleConfig",
    "FeatureConfig",
    "FeatureExtractor",
    "KalmanConfig",
    "LabelConfig",
    "ModelEstimate",
    "MonotoneMap",
    "ParticleFilterConfig",
    "RiskConfig",
    "RiskEstimate",
    "RiskEstimator",
    "RiskParams",
    "RiskScene",
    "load_default_params",
    "load_real_calibration",
]

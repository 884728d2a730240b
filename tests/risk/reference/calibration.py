"""Reference (pre-optimisation) member calibration map, kept verbatim for the equivalence test."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from tests.risk.reference.estimate import ModelEstimate

FloatArray = NDArray[np.float64]
PROB_FLOOR = 1e-6


def clipped_logit(p: FloatArray) -> FloatArray:
    q = np.clip(p, PROB_FLOOR, 1.0 - PROB_FLOOR)
    return np.asarray(np.log(q) - np.log1p(-q))


def apply_map(p: FloatArray, scale: float, bias: float) -> FloatArray:
    """``sigmoid(a logit(p) + b)``."""
    return np.asarray(0.5 * (1.0 + np.tanh(0.5 * (scale * clipped_logit(p) + bias))))


def calibrate(est: ModelEstimate, scale: float, bias: float) -> ModelEstimate:
    """Map a member's estimate: mean and quantile through the map (a quantile of an increasing
    map of r is the map of r's quantile), variance by the delta method at the mean."""
    if scale == 1.0 and bias == 0.0:
        return est
    mean = apply_map(est.mean, scale, bias)
    q = np.clip(est.mean, PROB_FLOOR, 1.0 - PROB_FLOOR)
    slope = scale * mean * (1.0 - mean) / (q * (1.0 - q))
    return ModelEstimate(mean=mean, variance=est.variance * slope**2,
                         upper_quantile=apply_map(est.upper_quantile, scale, bias))

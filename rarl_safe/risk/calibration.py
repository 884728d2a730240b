"""The members' calibration maps ``p -> sigmoid(a logit(p) + b)`` as applied every step
(docs/risk.md, "Member calibration"); they are fitted offline on whole validation sequences
(:mod:`rarl_safe.risk.offline.sequence_calibration`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.estimate import ModelEstimate

FloatArray = NDArray[np.float64]
PROB_FLOOR = 1e-6


def _floored(p: FloatArray) -> FloatArray:
    """``p`` clipped to [PROB_FLOOR, 1 - PROB_FLOOR] (min/max: cheaper than np.clip)."""
    return np.minimum(np.maximum(p, PROB_FLOOR), 1.0 - PROB_FLOOR)


def clipped_logit(p: FloatArray) -> FloatArray:
    q = _floored(np.asarray(p, dtype=float))
    return np.asarray(np.log(q) - np.log1p(-q))


def apply_map(p: FloatArray, scale: float, bias: float) -> FloatArray:
    """``sigmoid(a logit(p) + b)``."""
    return np.asarray(0.5 * (1.0 + np.tanh(0.5 * (scale * clipped_logit(p) + bias))))


def calibrate(est: ModelEstimate, scale: float, bias: float) -> ModelEstimate:
    """Map a member's estimate: mean and quantile through the map (a quantile of an increasing
    map of r is the map of r's quantile), variance by the delta method at the mean."""
    if scale == 1.0 and bias == 0.0:
        return est
    q = np.empty((2, est.mean.shape[0]))  # mean and upper quantile mapped together
    q[0], q[1] = est.mean, est.upper_quantile
    q = _floored(q)
    mapped = scale * (np.log(q) - np.log1p(-q))
    mapped += bias
    mapped *= 0.5
    np.tanh(mapped, out=mapped)
    mapped += 1.0
    mapped *= 0.5
    mean, q_mean = mapped[0], q[0]
    slope = scale * mean * (1.0 - mean) / (q_mean * (1.0 - q_mean))
    # the delta method explodes where the raw mean sits on the probability floor; no
    # distribution on [0, 1] with mean m has a variance above m (1 - m) (Bhatia-Davis)
    variance = np.minimum(est.variance * slope**2, mean * (1.0 - mean))
    return ModelEstimate(mean=mean, variance=variance, upper_quantile=mapped[1])

"""The estimator's per-step arithmetic for all members at once (``RiskEstimator``).

At the scene sizes of a rollout (tens of vehicles) a step's cost is the number of numpy calls,
not the arithmetic, so every linear function of the standardised features that the members
read (the particle filter's tempered log likelihood ratio, the Kalman update's weighted
measurement, the logistic model's calibrated logit and the first factor of its variance's
quadratic form) is one column of one matrix, applied in one product; the members' calibration
maps run on one stacked array, and the ensemble sums into one buffer. The results are those
of ``params.log_likelihood_ratio``, ``KalmanRisk.update``, ``logistic_estimate``,
``calibrate`` and ``combine_weighted`` up to rounding (the sums are regrouped:
``tests/risk/test_fast_path.py`` holds them to 1e-12 of the recorded outputs).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.calibration import PROB_FLOOR
from rarl_safe.risk.estimate import ModelEstimate
from rarl_safe.risk.params import RiskParams

FloatArray = NDArray[np.float64]
PF, KALMAN, LOGISTIC = 0, 1, 2
"""Columns of the projection (and member order, as in ``MODEL_NAMES``)."""


class Projection:
    """``[1, z] @ matrix``: the members' linear terms of the standardised features ``z``."""

    def __init__(self, params: RiskParams, kalman_weighted_slope: FloatArray,
                 kalman_offset: FloatArray) -> None:
        n_features = params.feature_mean.shape[0]
        self.mean, self.std = params.feature_mean, params.feature_std
        matrix = np.zeros((n_features + 1, 3 + n_features + 1))
        # particle filter: scale * (z - midpoint) . direction + bias
        direction = params.lda_direction
        midpoint = 0.5 * (params.class_means[0] + params.class_means[1])
        matrix[0, PF] = params.llr_bias - params.llr_scale * float(midpoint @ direction)
        matrix[1:, PF] = params.llr_scale * direction
        # Kalman: (z - c) . (alpha R^-1 H); the update subtracts prior * H . (alpha R^-1 H)
        matrix[0, KALMAN] = -float(kalman_offset @ kalman_weighted_slope)
        matrix[1:, KALMAN] = kalman_weighted_slope
        # logistic: a * ([1, z] . coef) + b, and a^2 [1, z] Cov [1, z]^T (first factor)
        a = params.platt_scale
        matrix[:, LOGISTIC] = a * params.logistic_coef
        matrix[0, LOGISTIC] += params.platt_bias
        matrix[:, 3:] = (a * a) * params.logistic_covariance
        self.matrix = matrix
        self._design: dict[int, FloatArray] = {}

    def design(self, raw: FloatArray) -> FloatArray:
        """(N, F + 1) ``[1, (raw - mean) / std]`` in a buffer reused while N is unchanged
        (its first column stays 1)."""
        n = raw.shape[0]
        buf = self._design.get(n)
        if buf is None:
            if len(self._design) > 64:  # vehicle counts vary: keep the cache bounded
                self._design.clear()
            buf = np.empty((n, raw.shape[1] + 1))
            buf[:, 0] = 1.0
            self._design[n] = buf
        z = buf[:, 1:]
        np.subtract(raw, self.mean, out=z)
        z /= self.std
        return buf

    def apply(self, design: FloatArray) -> FloatArray:
        """(N, 3 + F + 1): log LR, Kalman measurement, logistic logit, covariance factor."""
        return np.asarray(design @ self.matrix)


def logistic_member(projected: FloatArray, design: FloatArray,
                    z_quantile: float) -> ModelEstimate:
    """The calibrated logistic model (as ``logistic_estimate``) from the projection."""
    logit = projected[:, LOGISTIC]
    quad = projected[:, 3:] * design
    var = quad.sum(axis=1)
    np.maximum(var, 0.0, out=var)
    both = np.empty((2, logit.shape[0]))  # mean and upper quantile through one sigmoid
    both[0] = logit
    np.sqrt(var, out=both[1])
    both[1] *= z_quantile
    both[1] += logit
    both *= 0.5
    np.tanh(both, out=both)
    both += 1.0
    both *= 0.5
    mean, upper = both[0], both[1]
    spread = mean * (1.0 - mean)
    spread *= spread
    spread *= var
    return ModelEstimate(mean=mean, variance=spread, upper_quantile=np.maximum(upper, mean))


class MemberMaps:
    """The members' calibration maps ``p -> sigmoid(a logit(p) + b)`` applied together."""

    def __init__(self, maps: FloatArray, run: list[bool]) -> None:
        self.mapped = [k for k in range(3) if run[k] and not (maps[k, 0] == 1.0
                                                              and maps[k, 1] == 0.0)]
        rows = np.repeat(np.asarray(self.mapped, dtype=np.int64), 2)
        self.scale = np.asarray(maps[rows, 0], dtype=float)[:, None]
        self.bias = np.asarray(maps[rows, 1], dtype=float)[:, None]
        self.scale_of = {k: float(maps[k, 0]) for k in self.mapped}

    def apply(self, members: list[ModelEstimate | None]) -> list[ModelEstimate | None]:
        """Each mapped member's mean and upper quantile through its map, the variance by the
        delta method at the mean (as ``calibration.calibrate``)."""
        if not self.mapped:
            return members
        n = next(m for m in members if m is not None).mean.shape[0]
        q = np.empty((2 * len(self.mapped), n))
        for j, k in enumerate(self.mapped):
            est = members[k]
            assert est is not None
            q[2 * j], q[2 * j + 1] = est.mean, est.upper_quantile
        np.maximum(q, PROB_FLOOR, out=q)
        np.minimum(q, 1.0 - PROB_FLOOR, out=q)
        mapped = np.log(q)
        mapped -= np.log1p(-q)
        mapped *= self.scale
        mapped += self.bias
        mapped *= 0.5
        np.tanh(mapped, out=mapped)
        mapped += 1.0
        mapped *= 0.5
        out = list(members)
        for j, k in enumerate(self.mapped):
            est = members[k]
            assert est is not None
            mean, q_mean = mapped[2 * j], q[2 * j]
            slope = self.scale_of[k] * mean * (1.0 - mean) / (q_mean * (1.0 - q_mean))
            out[k] = ModelEstimate(mean=mean, variance=est.variance * slope**2,
                                   upper_quantile=mapped[2 * j + 1])
        return out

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
from rarl_safe.risk.config import EnsembleConfig
from rarl_safe.risk.estimate import MODEL_NAMES, ModelEstimate, RiskEstimate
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


def logistic_member(projected: FloatArray, design: FloatArray, z_quantile: float,
                    out: FloatArray | None = None) -> ModelEstimate:
    """The calibrated logistic model (as ``logistic_estimate``) from the projection; ``out``:
    an optional (3, N) array for its mean, variance and upper quantile."""
    logit = projected[:, LOGISTIC]
    quad = projected[:, 3:] * design
    var = np.add.reduce(quad, axis=1)
    np.maximum(var, 0.0, out=var)
    if out is None:
        out = np.empty((3, logit.shape[0]))
    both = out[::2]  # mean and upper quantile through one sigmoid
    both[0] = logit
    np.sqrt(var, out=both[1])
    both[1] *= z_quantile
    both[1] += logit
    both *= 0.5
    np.tanh(both, out=both)
    both += 1.0
    both *= 0.5
    mean, upper = both[0], both[1]
    spread = np.subtract(1.0, mean, out=out[1])
    spread *= mean  # mean (1 - mean)
    spread *= spread
    spread *= var
    np.maximum(upper, mean, out=upper)
    return ModelEstimate(mean=mean, variance=spread, upper_quantile=upper)


class MemberMaps:
    """The members' calibration maps ``p -> sigmoid(a logit(p) + b)`` applied together."""

    def __init__(self, maps: FloatArray, run: list[bool]) -> None:
        self.mapped = [k for k in range(3) if run[k] and not (maps[k, 0] == 1.0
                                                              and maps[k, 1] == 0.0)]
        rows = np.repeat(np.asarray(self.mapped, dtype=np.int64), 2)
        self.scale = np.asarray(maps[rows, 0], dtype=float)[:, None]
        self.bias = np.asarray(maps[rows, 1], dtype=float)[:, None]
        self.member_scale = np.asarray(maps[self.mapped, 0], dtype=float)[:, None]
        """(J, 1) the mapped members' scales ``a_m``, in the order of ``mapped``."""
        index = np.asarray(self.mapped, dtype=np.int64)
        self._block: slice | NDArray[np.int64] = (
            slice(self.mapped[0], self.mapped[-1] + 1)
            if self.mapped and self.mapped == list(range(self.mapped[0], self.mapped[-1] + 1))
            else index)  # the mapped members' rows of a stacked array: a view when contiguous
        self._scale3 = self.member_scale[:, :, None]
        self._bias3 = np.asarray(maps[index, 1], dtype=float)[:, None, None]

    def apply(self, members: list[ModelEstimate | None]) -> list[ModelEstimate | None]:
        """Each mapped member's mean and upper quantile through its map, the variance by the
        delta method at the mean (as ``calibration.calibrate``; the mapped members' rows are
        stacked, so each step is one call for all of them)."""
        if not self.mapped:
            return members
        first = members[self.mapped[0]]  # a mapped member has run
        assert first is not None
        n = first.mean.shape[0]
        n_mapped = len(self.mapped)
        q = np.empty((2 * n_mapped, n))  # rows 2j, 2j + 1: member j's mean and upper quantile
        var = np.empty((n_mapped, n))
        for j, k in enumerate(self.mapped):
            est = members[k]
            assert est is not None
            q[2 * j], q[2 * j + 1], var[j] = est.mean, est.upper_quantile, est.variance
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
        # delta method: variance * slope^2, slope = a p'(1 - p') / (p (1 - p)) at the mean,
        # the products in the order of calibrate's
        mean, q_mean = mapped[0::2], q[0::2]
        slope = self.member_scale * mean
        slope *= 1.0 - mean
        denominator = 1.0 - q_mean
        denominator *= q_mean
        slope /= denominator
        slope *= slope
        var *= slope
        np.minimum(var, mean * (1.0 - mean), out=var)  # Bhatia-Davis bound, as calibrate's
        out = list(members)
        for j, k in enumerate(self.mapped):
            out[k] = ModelEstimate(mean=mapped[2 * j], variance=var[j],
                                   upper_quantile=mapped[2 * j + 1])
        return out

    def calibrate_and_combine(self, ids: tuple[str, ...], stacked: FloatArray,
                              members: list[ModelEstimate | None], weights: FloatArray,
                              cfg: EnsembleConfig) -> RiskEstimate:
        """:meth:`apply` and ``combine_weighted`` on the members' outputs stacked in
        ``stacked`` (3 members, 3: mean, variance, upper quantile; N), which ``members`` are
        views of (zeros for a member not run). The mapped members are calibrated in place, so
        no output is copied; the same operations in the same order as the two functions."""
        if self.mapped:
            raw = stacked[self._block, ::2]  # (J, 2, N) means and upper quantiles
            q = np.maximum(raw, PROB_FLOOR)
            np.minimum(q, 1.0 - PROB_FLOOR, out=q)
            mapped = np.log(q)
            mapped -= np.log1p(-q)
            mapped *= self._scale3
            mapped += self._bias3
            mapped *= 0.5
            np.tanh(mapped, out=mapped)
            mapped += 1.0
            mapped *= 0.5
            mean, q_mean = mapped[:, 0], q[:, 0]
            slope = self.member_scale * mean
            slope *= 1.0 - mean
            denominator = 1.0 - q_mean
            denominator *= q_mean
            slope /= denominator
            slope *= slope
            slope *= stacked[self._block, 1]  # the mapped variance (delta method) ...
            np.minimum(slope, mean * (1.0 - mean), out=slope)  # ... at most m (1 - m)
            stacked[self._block, ::2] = mapped
            stacked[self._block, 1] = slope
        # the ensemble: weighted sums of mean, mean^2 + variance and upper quantile
        second = stacked[:, 0] * stacked[:, 0]
        second += stacked[:, 1]
        second *= weights[:, None]
        ends = stacked[:, ::2] * weights[:, None, None]
        total = ends[0] + ends[1]
        total += ends[2]
        np.maximum(total, 0.0, out=total)  # mean and upper quantile, clipped to [0, 1]
        np.minimum(total, 1.0, out=total)
        var = second[0] + second[1]
        var += second[2]
        var -= total[0] * total[0]
        np.maximum(var, 0.0, out=var)
        np.minimum(var, total[0] * (1.0 - total[0]), out=var)  # as combine's: at most p (1 - p)
        ran = {MODEL_NAMES[k]: est for k, est in enumerate(members) if est is not None}
        return RiskEstimate(ids=ids, mean=total[0], variance=var, upper_quantile=total[1],
                            members=ran, shield_statistic=cfg.shield_statistic)

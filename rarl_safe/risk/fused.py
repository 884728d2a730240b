"""The estimator's per-step arithmetic for all members at once (``RiskEstimator``).

At the scene sizes of a rollout (tens of vehicles) a step's cost is the number of numpy calls,
not the arithmetic, so every linear function of the standardised features that the members
read (the particle filter's tempered log likelihood ratio, the Kalman update's weighted
measurement, the logistic model's calibrated logit and the first factor of its variance's
quadratic form) is one column of one matrix, applied in one product (BLAS); the rest (the
Kalman update, the logistic member, the calibration maps and the ensemble) runs in compiled
kernels (``_kernels_estimator``) on one stacked array, around numpy's two ``tanh`` calls
(:func:`members_and_ensemble`), with the operations of the numpy version
(``tests/risk/reference_estimator.py``) in its order: bit for bit the same. The results are those
of ``params.log_likelihood_ratio``, ``KalmanRisk.update``, ``logistic_estimate``,
``calibrate`` and ``combine_weighted`` up to rounding (the sums are regrouped:
``tests/risk/test_fast_path.py`` holds them to 1e-12 of the recorded outputs).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk._kernels_estimator import (
    calibrate_and_ensemble,
    calibration_before_tanh,
    logistic_after_tanh,
    logistic_before_tanh,
    members_after_tanh,
    members_before_tanh,
    standardise_into,
)
from rarl_safe.risk.calibration import PROB_FLOOR
from rarl_safe.risk.config import EnsembleConfig
from rarl_safe.risk.estimate import MODEL_NAMES, ModelEstimate, RiskEstimate, member_buffer
from rarl_safe.risk.kalman import KalmanRisk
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
        standardise_into(raw, self.mean, self.std, buf)
        return buf

    def apply(self, design: FloatArray) -> FloatArray:
        """(N, 3 + F + 1): log LR, Kalman measurement, logistic logit, covariance factor."""
        return np.asarray(design @ self.matrix)


def logistic_member(projected: FloatArray, design: FloatArray, z_quantile: float,
                    out: FloatArray | None = None) -> ModelEstimate:
    """The calibrated logistic model (as ``logistic_estimate``) from the projection; ``out``:
    an optional (3, N) array for its mean, variance and upper quantile."""
    n, width = design.shape
    if projected.shape != (n, 3 + width):  # the kernels do not check bounds
        raise ValueError(f"projected must have shape ({n}, {3 + width}) for a design of shape "
                         f"{design.shape}, got {projected.shape}")
    out = member_buffer(out, n)
    logistic_before_tanh(projected, design, LOGISTIC, z_quantile, out)
    both = out[::2]  # mean and upper quantile through one (numpy's) tanh
    np.tanh(both, out=both)
    logistic_after_tanh(out)
    return ModelEstimate(mean=out[0], variance=out[1], upper_quantile=out[2])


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
        self._mapped_index = index
        self._scale_flat = np.ascontiguousarray(maps[index, 0], dtype=float)
        self._bias_flat = np.ascontiguousarray(maps[index, 1], dtype=float)
        self._buffers: tuple[FloatArray, FloatArray] | None = None

    def _scratch(self, n: int) -> tuple[FloatArray, FloatArray]:
        """The maps' (J, 2, N) clipped inputs and half logits, reused while N is unchanged."""
        got = self._buffers
        if got is None or got[0].shape[2] != n:
            shape = (len(self.mapped), 2, n)
            got = (np.empty(shape), np.empty(shape))
            self._buffers = got
        return got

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
                              cfg: EnsembleConfig, logistic_after_tanh: bool = False,
                              ) -> RiskEstimate:
        """:meth:`apply` and ``combine_weighted`` on the members' outputs stacked in
        ``stacked`` (3 members, 3: mean, variance, upper quantile; N), which ``members`` are
        views of (zeros for a member not run). The mapped members are calibrated in place, so
        no output is copied; the same operations in the same order as the two functions.
        ``logistic_after_tanh``: ``stacked[2]`` holds the logistic member after its ``tanh``
        only (:func:`members_and_ensemble`), finished here first."""
        if stacked.ndim != 3 or stacked.shape[:2] != (3, 3) or np.shape(weights) != (3,):
            raise ValueError(f"stacked must be (3, 3, N) and weights (3,), got "
                             f"{stacked.shape} and {np.shape(weights)}")
        n = stacked.shape[2]
        n_mapped = self._mapped_index.shape[0]
        q, mapped = self._scratch(n)
        if logistic_after_tanh:  # the logistic member's last stage first (one kernel call)
            members_after_tanh(True, stacked, self._mapped_index, self._scale_flat,
                               self._bias_flat, PROB_FLOOR, q, mapped)
        elif n_mapped:
            calibration_before_tanh(stacked, self._mapped_index, self._scale_flat,
                                    self._bias_flat, PROB_FLOOR, q, mapped)
        if n_mapped:
            np.tanh(mapped, out=mapped)  # numpy's tanh, on the same (J, 2, N) layout as before
        result = np.empty((3, n))  # the ensemble's mean, upper quantile and variance
        total, var = result[:2], result[2]
        calibrate_and_ensemble(stacked, self._mapped_index, self._scale_flat, q, mapped,
                               np.asarray(weights, dtype=float), total, var)
        ran = {MODEL_NAMES[k]: est for k, est in enumerate(members) if est is not None}
        return RiskEstimate(ids=ids, mean=total[0], variance=var, upper_quantile=total[1],
                            members=ran, shield_statistic=cfg.shield_statistic)


_NO_STATE = np.zeros(0)


def members_and_ensemble(ids: tuple[str, ...], kalman: KalmanRisk, maps: MemberMaps,
                         projected: FloatArray, design: FloatArray, z_quantile: float,
                         stacked: FloatArray, members: list[ModelEstimate | None],
                         run: list[bool], weights: FloatArray,
                         cfg: EnsembleConfig) -> RiskEstimate:
    """The Kalman update (as ``KalmanRisk.update_projected``), the logistic member (as
    :func:`logistic_member`), the calibration maps and the ensemble (as
    :meth:`MemberMaps.calibrate_and_combine`) after the particle filter's row of ``stacked``
    (``members[0]``): three kernel calls around numpy's two ``tanh`` calls, the same
    operations in the same order."""
    n = len(ids)
    risk = var = post = post_var = _NO_STATE
    if run[KALMAN]:
        risk, var = kalman.state(ids)
        post, post_var = np.empty(n), np.empty(n)  # the new state (the estimate's are copies)
    members_before_tanh(run[KALMAN], run[LOGISTIC], risk, var, projected, design, KALMAN,
                        LOGISTIC, kalman.base_rate, kalman.cfg.mean_reversion,
                        kalman.cfg.process_var, kalman.information, kalman.z_quantile,
                        z_quantile, post, post_var, stacked)
    for k in (KALMAN, LOGISTIC):
        if run[k]:
            members[k] = ModelEstimate(mean=stacked[k, 0], variance=stacked[k, 1],
                                       upper_quantile=stacked[k, 2])
    if run[KALMAN]:
        kalman.set_state(ids, post, post_var)
    if run[LOGISTIC]:
        both = stacked[LOGISTIC, ::2]  # as logistic_member: mean and upper quantile together
        np.tanh(both, out=both)
    return maps.calibrate_and_combine(ids, stacked, members, weights, cfg,
                                      logistic_after_tanh=run[LOGISTIC])

"""Compiled kernels of the estimator's members after the particle filter: the Kalman update,
the logistic model, the calibration maps and the ensemble (``RiskEstimator._update``).

The numpy implementation's operations (``tests/risk/reference_estimator.py``) in the same
order, so the results agree to the last bit. ``tanh`` stays in numpy (its SIMD ``tanh``
differs from libm's in the last bit), so the members that need it are split into a kernel
before and one after that call. Comparisons leave a NaN as ``np.maximum`` / ``np.minimum`` do.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from rarl_safe.risk._kernels_sum import pairwise_sum

FloatArray = NDArray[np.float64]


@njit(cache=True, error_model="numpy")
def kalman_step(risk: FloatArray, var: FloatArray, measurement: FloatArray, base_rate: float,
                mean_reversion: float, process_var: float, information: float,
                z_quantile: float, post: FloatArray, post_var: FloatArray,
                out: FloatArray) -> None:  # pragma: no cover - compiled
    """``KalmanRisk.update_projected``: the posterior risk and variance into ``post`` and
    ``post_var`` (the new state) and mean, variance, clipped upper quantile into ``out``."""
    for i in range(risk.shape[0]):
        prior = base_rate - risk[i]
        prior *= mean_reversion
        prior += risk[i]
        pv = 1.0 / (var[i] + process_var)
        pv += information
        pv = 1.0 / pv
        p = (measurement[i] - prior * information) * pv
        p += prior
        if p < 0.0:
            p = 0.0
        if p > 1.0:
            p = 1.0
        post[i] = p
        post_var[i] = pv
        out[0, i] = p
        out[1, i] = pv
        upper = math.sqrt(pv) * z_quantile
        upper += p
        if upper < 0.0:
            upper = 0.0
        if upper > 1.0:
            upper = 1.0
        out[2, i] = upper


@njit(cache=True, error_model="numpy")
def logistic_before_tanh(projected: FloatArray, design: FloatArray, logit_column: int,
                         z_quantile: float, out: FloatArray) -> None:  # pragma: no cover
    """The logistic member up to its ``tanh``: ``out[0]`` and ``out[2]`` get half the logit
    of the mean and of the upper quantile, ``out[1]`` the logit's variance."""
    n, width = design.shape
    quad = np.empty(width)
    first = projected.shape[1] - width  # the covariance factor's columns follow the members'
    for i in range(n):
        for j in range(width):
            quad[j] = projected[i, first + j] * design[i, j]
        var = pairwise_sum(quad)
        if var < 0.0:
            var = 0.0
        logit = projected[i, logit_column]
        out[1, i] = var
        out[0, i] = logit * 0.5
        upper = math.sqrt(var) * z_quantile
        upper += logit
        out[2, i] = upper * 0.5


@njit(cache=True, error_model="numpy")
def logistic_after_tanh(out: FloatArray) -> None:  # pragma: no cover - compiled
    """The logistic member after ``tanh`` of ``out[0]`` and ``out[2]``: mean, delta-method
    variance ``(m (1 - m))^2 var`` and upper quantile (at least the mean), in place."""
    for i in range(out.shape[1]):
        mean = out[0, i] + 1.0
        mean *= 0.5
        upper = out[2, i] + 1.0
        upper *= 0.5
        spread = (1.0 - mean) * mean
        spread *= spread
        spread *= out[1, i]
        if upper < mean:
            upper = mean
        out[0, i] = mean
        out[1, i] = spread
        out[2, i] = upper


@njit(cache=True, error_model="numpy")
def calibration_before_tanh(stacked: FloatArray, mapped: NDArray[np.int64],
                            scale: FloatArray, bias: FloatArray, floor: float,
                            q: FloatArray, half_logit: FloatArray) -> None:  # pragma: no cover
    """The calibration maps up to their ``tanh``: for the ``mapped`` members of ``stacked``
    (member, statistic, vehicle), the clipped mean and upper quantile into ``q`` (J, 2, N)
    and half the mapped logit ``a logit(q) + b`` into ``half_logit`` (J, 2, N)."""
    n = stacked.shape[2]
    for a in range(mapped.shape[0]):
        m = mapped[a]
        for s in range(2):
            row = 2 * s  # mean, upper quantile
            for i in range(n):
                p = stacked[m, row, i]
                if p < floor:
                    p = floor
                if p > 1.0 - floor:
                    p = 1.0 - floor
                q[a, s, i] = p
                v = math.log(p)
                v -= math.log1p(-p)
                v *= scale[a]
                v += bias[a]
                half_logit[a, s, i] = v * 0.5


@njit(cache=True, error_model="numpy")
def calibrate_and_ensemble(stacked: FloatArray, mapped: NDArray[np.int64], scale: FloatArray,
                           q: FloatArray, tanh_logit: FloatArray, weights: FloatArray,
                           total: FloatArray, var_out: FloatArray) -> None:  # pragma: no cover
    """The calibration maps after ``tanh`` (mapped mean and upper quantile, delta-method
    variance at most ``m (1 - m)``) written into ``stacked``, then the ensemble: the clipped
    weighted mean and upper quantile into ``total`` (2, N), the mixture variance into
    ``var_out``."""
    n = stacked.shape[2]
    for a in range(mapped.shape[0]):
        m = mapped[a]
        for i in range(n):
            mean = tanh_logit[a, 0, i] + 1.0
            mean *= 0.5
            upper = tanh_logit[a, 1, i] + 1.0
            upper *= 0.5
            q_mean = q[a, 0, i]
            slope = scale[a] * mean
            slope *= 1.0 - mean
            denominator = 1.0 - q_mean
            denominator *= q_mean
            slope /= denominator
            slope *= slope
            slope *= stacked[m, 1, i]
            bound = mean * (1.0 - mean)
            if slope > bound:
                slope = bound
            stacked[m, 0, i] = mean
            stacked[m, 1, i] = slope
            stacked[m, 2, i] = upper
    w0, w1, w2 = weights[0], weights[1], weights[2]
    for i in range(n):
        s0 = stacked[0, 0, i] * stacked[0, 0, i] + stacked[0, 1, i]
        s1 = stacked[1, 0, i] * stacked[1, 0, i] + stacked[1, 1, i]
        s2 = stacked[2, 0, i] * stacked[2, 0, i] + stacked[2, 1, i]
        s0 *= w0
        s1 *= w1
        s2 *= w2
        for s in range(2):
            t = stacked[0, 2 * s, i] * w0 + stacked[1, 2 * s, i] * w1
            t += stacked[2, 2 * s, i] * w2
            if t < 0.0:
                t = 0.0
            if t > 1.0:
                t = 1.0
            total[s, i] = t
        mean = total[0, i]
        var = s0 + s1
        var += s2
        var -= mean * mean
        if var < 0.0:
            var = 0.0
        bound = mean * (1.0 - mean)
        if var > bound:
            var = bound
        var_out[i] = var


@njit(cache=True, error_model="numpy")
def standardise_into(raw: FloatArray, mean: FloatArray, std: FloatArray,
                     design: FloatArray) -> None:  # pragma: no cover - compiled
    """``design[:, 1:] = (raw - mean) / std`` (the design matrix's first column is 1)."""
    n, f = raw.shape
    for i in range(n):
        for j in range(f):
            design[i, j + 1] = (raw[i, j] - mean[j]) / std[j]


@njit(cache=True, error_model="numpy")
def members_before_tanh(run_kalman: bool, run_logistic: bool, risk: FloatArray,
                        var: FloatArray, projected: FloatArray, design: FloatArray,
                        kalman_column: int, logistic_column: int, base_rate: float,
                        mean_reversion: float, process_var: float, information: float,
                        kalman_z: float, logistic_z: float, post: FloatArray,
                        post_var: FloatArray, stacked: FloatArray) -> None:  # pragma: no cover
    """The estimator's Kalman update (:func:`kalman_step` into ``stacked[1]``, the new state
    into ``post`` and ``post_var``) and the logistic member up to its ``tanh``
    (:func:`logistic_before_tanh` into ``stacked[2]``), each when it runs."""
    if run_kalman:
        kalman_step(risk, var, projected[:, kalman_column], base_rate, mean_reversion,
                    process_var, information, kalman_z, post, post_var, stacked[1])
    if run_logistic:
        logistic_before_tanh(projected, design, logistic_column, logistic_z, stacked[2])


@njit(cache=True, error_model="numpy")
def members_after_tanh(run_logistic: bool, stacked: FloatArray, mapped: NDArray[np.int64],
                       scale: FloatArray, bias: FloatArray, floor: float, q: FloatArray,
                       half_logit: FloatArray) -> None:  # pragma: no cover - compiled
    """The logistic member after its ``tanh`` (:func:`logistic_after_tanh`), then the
    calibration maps up to theirs (:func:`calibration_before_tanh`)."""
    if run_logistic:
        logistic_after_tanh(stacked[2])
    calibration_before_tanh(stacked, mapped, scale, bias, floor, q, half_logit)

"""Compiled kernels of the estimator's step after the features (``RiskEstimator._update``):
one call per step (:func:`estimator_step`) for the projection, the particle filter
(``kernels.particle.pf_step``), the Kalman update, the logistic model, the calibration maps and
the ensemble, so that a step costs one dispatch instead of a dozen numpy and kernel calls.

The numpy implementation (``tests/risk/reference_estimator.py``) up to rounding (the tests hold
them to 1e-12, absolute 1e-15): the projection's dot products are plain loops instead of BLAS,
libm's ``log`` and ``exp`` instead of numpy's SIMD ones, and two cheaper forms: the sigmoid as
``1 / (1 + exp(-x))`` instead of ``0.5 (1 + tanh(x / 2))`` and the logit as one ``log`` of
``p / (1 - p)`` (the same to an absolute 1e-16, the reference's own accuracy for small
probabilities). Comparisons leave a NaN as ``np.maximum`` / ``np.minimum`` do.

numba's on-disk cache (``cache=True``) checks this file only, while the functions of
``kernels/particle.py`` and ``kernels/sum.py`` are compiled into :func:`estimator_step`:
``kernels._cache_guard`` removes the kernels' cache when any kernel file changes.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from rarl_safe.risk.kernels.particle import pf_step
from rarl_safe.risk.kernels.sum import pairwise_sum

FloatArray = NDArray[np.float64]
_SQRT_HALF = math.sqrt(0.5)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)

# the estimator's per-parameter constants, packed once (``fused.pack_estimator``)
E_KF_BASE, E_KF_REVERSION, E_KF_PROCESS_VAR, E_KF_INFORMATION, E_KF_Z = 0, 1, 2, 3, 4
E_LOGISTIC_Z, E_FLOOR = 5, 6
E_RUN = 7  # 3 flags (1.0 = run): particle filter, Kalman, logistic
E_WEIGHT = 10  # 3 normalised ensemble weights
E_MAP_SCALE = 13  # 3 calibration map scales a
E_MAP_BIAS = 16  # 3 calibration map biases b
E_MAPPED = 19  # 3 flags: the member runs and its map is not the identity
E_SIZE = 22


@njit(cache=True, error_model="numpy")
def censored_unit_moments(m: float, v: float) -> tuple[float, float]:  # pragma: no cover
    """Mean and variance of ``Y = clip(X, 0, 1)``, ``X ~ N(m, v)`` (the normal censored to
    [0, 1]). With ``a = -m / s``, ``b = (1 - m) / s``, ``s = sqrt(v)`` and ``Z ~ N(0, 1)``,
    ``(Y - m) / s`` is ``a`` below, ``b`` above and ``Z`` between, so

        E[(Y - m) / s]   = a Phi(a) + b Q(b) + phi(a) - phi(b)
        E[(Y - m)^2/s^2] = a^2 Phi(a) + b^2 Q(b) + Phi(b) - Phi(a) + a phi(a) - b phi(b)

    (``Q = 1 - Phi``): moments about ``m``, so that the variance's difference stays well
    conditioned for ``m`` in [0, 1] (raw moments ``E[Y^2] - E[Y]^2`` cancel when the variance
    is small). Rounding far outside [0, 1] (``|m| / s`` in the thousands, where ``a^2`` and
    the squared first moment nearly cancel) is absorbed by the bounds every distribution on
    [0, 1] obeys: the mean in [0, 1], the variance in [0, mean (1 - mean)]. ``v <= 0``:
    ``(clip(m), 0)``; a NaN stays NaN."""
    if v != v or m != m:
        return m + v, m + v
    if v <= 0.0:
        return _clip(m, 0.0, 1.0), 0.0
    s = math.sqrt(v)
    a = -m / s
    b = (1.0 - m) / s
    cdf_a = 0.5 * math.erfc(-a * _SQRT_HALF)
    tail_b = 0.5 * math.erfc(b * _SQRT_HALF)
    pdf_a = math.exp(-0.5 * a * a) * _INV_SQRT_2PI
    pdf_b = math.exp(-0.5 * b * b) * _INV_SQRT_2PI
    first = a * cdf_a + b * tail_b + pdf_a - pdf_b
    second = a * a * cdf_a + b * b * tail_b + (1.0 - cdf_a - tail_b) + a * pdf_a - b * pdf_b
    mean = _clip(m + s * first, 0.0, 1.0)
    var = _clip(v * (second - first * first), 0.0, mean * (1.0 - mean))
    return mean, var


@njit(cache=True, error_model="numpy")
def censored_moments(m: FloatArray, v: FloatArray, mean: FloatArray,
                     var: FloatArray) -> None:  # pragma: no cover - compiled
    """:func:`censored_unit_moments` elementwise, into ``mean`` and ``var``."""
    for i in range(m.shape[0]):
        mean[i], var[i] = censored_unit_moments(m[i], v[i])


@njit(cache=True, error_model="numpy")
def _kalman_row(risk: float, var: float, measurement: float, base_rate: float,
                mean_reversion: float, process_var: float, information: float,
                z_quantile: float) -> tuple[float, float, float, float, float]:  # pragma: no cover
    """One vehicle's Kalman update: the new state (the posterior mean clipped to [0, 1], the
    posterior variance) and the estimate, the Gaussian posterior censored to [0, 1]: its mean,
    variance (:func:`censored_unit_moments`) and upper quantile (the clipped Gaussian one,
    at least the mean: the shield's statistic never undercuts the mean)."""
    prior = base_rate - risk
    prior *= mean_reversion
    prior += risk
    pv = 1.0 / (var + process_var)
    pv += information
    pv = 1.0 / pv
    m = (measurement - prior * information) * pv
    m += prior
    p = _clip(m, 0.0, 1.0)
    upper = math.sqrt(pv) * z_quantile
    upper += m
    upper = _clip(upper, 0.0, 1.0)
    mean, spread = censored_unit_moments(m, pv)
    if upper < mean:  # over 90 % of the mass at 0: the quantile 0 would undercut the mean
        upper = mean
    return p, pv, mean, spread, upper


@njit(cache=True, error_model="numpy")
def kalman_step(risk: FloatArray, var: FloatArray, measurement: FloatArray, base_rate: float,
                mean_reversion: float, process_var: float, information: float,
                z_quantile: float, post: FloatArray, post_var: FloatArray,
                out: FloatArray) -> None:  # pragma: no cover - compiled
    """``KalmanRisk.update_projected``: the posterior risk and variance into ``post`` and
    ``post_var`` (the new state) and the censored estimate's mean, variance and upper quantile
    into ``out``."""
    for i in range(risk.shape[0]):
        p, pv, mean, spread, upper = _kalman_row(risk[i], var[i], measurement[i], base_rate,
                                                 mean_reversion, process_var, information,
                                                 z_quantile)
        post[i] = p
        post_var[i] = pv
        out[0, i] = mean
        out[1, i] = spread
        out[2, i] = upper


@njit(cache=True, error_model="numpy")
def _clip(x: float, low: float, high: float) -> float:  # pragma: no cover - compiled
    """``x`` clipped to [low, high] (a NaN stays NaN, as with np.maximum / np.minimum)."""
    if x < low:
        x = low
    if x > high:
        x = high
    return x


@njit(cache=True, error_model="numpy")
def _sigmoid(x: float) -> float:  # pragma: no cover - compiled
    """``1 / (1 + exp(-x))`` (for the bounded logits of the members: ``exp`` cannot
    overflow to a NaN). The numpy version's ``0.5 (1 + tanh(x / 2))`` is the same to an
    absolute 1e-16; ``exp`` costs a third of ``tanh``."""
    return 1.0 / (1.0 + math.exp(-x))


@njit(cache=True, error_model="numpy")
def _logit(p: float) -> float:  # pragma: no cover - compiled
    """``log(p / (1 - p))``: one call instead of ``log(p) - log1p(-p)``, the same to an
    absolute 1e-16 for p in [1e-6, 1 - 1e-6] (``1 - p`` is exact above 0.5)."""
    return math.log(p / (1.0 - p))


@njit(cache=True, error_model="numpy")
def _calibrated(mean: float, var: float, upper: float, scale: float, bias: float,
                floor: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """A member's estimate through its map ``p -> sigmoid(a logit(p) + b)``: mean and upper
    quantile mapped, the variance by the delta method at the mean, at most ``m (1 - m)``."""
    q_mean = _clip(mean, floor, 1.0 - floor)
    q_upper = _clip(upper, floor, 1.0 - floor)
    mapped = _sigmoid(_logit(q_mean) * scale + bias)
    mapped_upper = _sigmoid(_logit(q_upper) * scale + bias)
    slope = scale * mapped
    slope *= 1.0 - mapped
    denominator = 1.0 - q_mean
    denominator *= q_mean
    slope /= denominator
    slope *= slope
    slope *= var
    bound = mapped * (1.0 - mapped)
    if slope > bound:
        slope = bound
    return mapped, slope, mapped_upper


@njit(cache=True, error_model="numpy")
def estimator_step(pf_c: FloatArray, c: FloatArray, tables: FloatArray, raw: FloatArray,
                   logit: FloatArray, weight: FloatArray, noise: FloatArray,
                   kf_risk: FloatArray, kf_var: FloatArray,
                   out: FloatArray, ess: FloatArray,
                   resampled: NDArray[np.bool_]) -> int:  # pragma: no cover - compiled
    """One estimator step from the (N, F) raw features: the members' estimates into
    ``out[0:3]`` (member; mean, variance, upper quantile; N; zeros for a member not run) and
    the ensemble's mean, variance and upper quantile into ``out[3]``; the particle filter's
    state (``logit``, ``weight``, ``ess``, ``resampled``: :func:`pf_step`, with
    this step's normal draws ``noise``) and the Kalman state (``kf_risk``, ``kf_var``) updated
    in place. Returns how many particle rows need resampling (``pf_resample``).

    ``tables``: (F + 1 + 2, 3 + F + 1), the projection matrix (its columns: log likelihood
    ratio, Kalman measurement, logistic logit, the logistic variance's covariance factor),
    then ``[0, feature mean]`` and ``[1, feature std]`` (``Projection.tables``); ``c``: the
    ``E_*`` constants, ``pf_c``: the particle filter's."""
    n, f = raw.shape
    width = f + 1
    columns = tables.shape[1]
    design = np.empty(width)
    row = np.empty(columns)
    projected = np.empty((n, 4))  # log LR, Kalman measurement, logit, the logit's variance
    design[0] = 1.0
    for i in range(n):
        for j in range(f):
            design[j + 1] = (raw[i, j] - tables[width, j + 1]) / tables[width + 1, j + 1]
        # [1, z] @ matrix, every column's sum in the order of j (the columns side by side:
        # independent sums, not one chain of dependent additions)
        for col in range(columns):
            row[col] = design[0] * tables[0, col]
        for j in range(1, width):
            for col in range(columns):
                row[col] += design[j] * tables[j, col]
        for col in range(3):
            projected[i, col] = row[col]
        for j in range(width):  # the quadratic form [1, z] Cov [1, z]^T, a numpy row sum
            design[j] *= row[3 + j]
        projected[i, 3] = pairwise_sum(design)
        design[0] = 1.0
    count = 0
    if c[E_RUN] != 0.0:
        count = pf_step(pf_c, projected[:, 0].copy(), logit, weight, noise, out[0], ess,
                        resampled)
    else:
        out[0] = 0.0
    run_kalman, run_logistic = c[E_RUN + 1] != 0.0, c[E_RUN + 2] != 0.0
    floor = c[E_FLOOR]
    w0, w1, w2 = c[E_WEIGHT], c[E_WEIGHT + 1], c[E_WEIGHT + 2]
    for i in range(n):
        if run_kalman:
            p, pv, mean, spread, upper = _kalman_row(
                kf_risk[i], kf_var[i], projected[i, 1], c[E_KF_BASE], c[E_KF_REVERSION],
                c[E_KF_PROCESS_VAR], c[E_KF_INFORMATION], c[E_KF_Z])
            kf_risk[i] = p
            kf_var[i] = pv
            out[1, 0, i], out[1, 1, i], out[1, 2, i] = mean, spread, upper
        else:
            out[1, 0, i], out[1, 1, i], out[1, 2, i] = 0.0, 0.0, 0.0
        if run_logistic:
            logit_i = projected[i, 2]
            var = projected[i, 3]
            if var < 0.0:
                var = 0.0
            mean = _sigmoid(logit_i)
            upper = _sigmoid(math.sqrt(var) * c[E_LOGISTIC_Z] + logit_i)
            spread = (1.0 - mean) * mean
            spread *= spread
            spread *= var
            if upper < mean:
                upper = mean
            out[2, 0, i], out[2, 1, i], out[2, 2, i] = mean, spread, upper
        else:
            out[2, 0, i], out[2, 1, i], out[2, 2, i] = 0.0, 0.0, 0.0
        for m in range(3):
            if c[E_MAPPED + m] != 0.0:
                out[m, 0, i], out[m, 1, i], out[m, 2, i] = _calibrated(
                    out[m, 0, i], out[m, 1, i], out[m, 2, i], c[E_MAP_SCALE + m],
                    c[E_MAP_BIAS + m], floor)
        # the ensemble: clipped weighted mean and upper quantile, mixture variance
        s0 = out[0, 0, i] * out[0, 0, i] + out[0, 1, i]
        s1 = out[1, 0, i] * out[1, 0, i] + out[1, 1, i]
        s2 = out[2, 0, i] * out[2, 0, i] + out[2, 1, i]
        s0 *= w0
        s1 *= w1
        s2 *= w2
        mean = out[0, 0, i] * w0 + out[1, 0, i] * w1
        mean += out[2, 0, i] * w2
        mean = _clip(mean, 0.0, 1.0)
        upper = out[0, 2, i] * w0 + out[1, 2, i] * w1
        upper += out[2, 2, i] * w2
        upper = _clip(upper, 0.0, 1.0)
        var = s0 + s1
        var += s2
        var -= mean * mean
        if var < 0.0:
            var = 0.0
        bound = mean * (1.0 - mean)
        if var > bound:
            var = bound
        out[3, 0, i], out[3, 1, i], out[3, 2, i] = mean, var, upper
    return count

"""The numpy implementation of the estimator's step after the features, as it was before the
compiled kernels (``rarl_safe/risk/kernels/estimator.py``): the reference the kernels are
tested against (``tests/risk/test_kernels_estimator.py``, to rounding). Test code only.

:func:`reference_update` runs ``RiskEstimator._update`` this way on an estimator's own state
(its particle filter, Kalman filter and random generator), so two estimators built alike can
be stepped side by side, one through the kernels and one through this.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr

from rarl_safe.risk.calibration import PROB_FLOOR
from rarl_safe.risk.estimate import MODEL_NAMES, ModelEstimate, RiskEstimate
from rarl_safe.risk.estimator import RiskEstimator
from rarl_safe.risk.fused import KALMAN, LOGISTIC, PF
from rarl_safe.risk.kalman import KalmanRisk
from rarl_safe.risk.kernels.normal import standard_normal_into
from rarl_safe.risk.kernels.particle import P_ESS_THRESHOLD, P_ESS_UNIFORM, P_KEEP, P_PULL
from rarl_safe.risk.particle import ParticleFilter, sigmoid

FloatArray = NDArray[np.float64]


def reference_systematic_resample(weight: FloatArray,
                                  rng: np.random.Generator) -> NDArray[np.int64]:
    """(R, K) kept indices: one flat ``searchsorted`` over the rows shifted by their number."""
    rows, k = weight.shape
    cumulative = np.add.accumulate(weight, axis=1)
    cumulative[:, -1] = 1.0
    points = rng.random((rows, 1))
    points = points + np.arange(k, dtype=float)[None, :]
    points /= k
    if rows > 1:
        offset = np.arange(rows, dtype=float).reshape(rows, 1)
        points += offset
        cumulative += offset
    flat = np.searchsorted(cumulative.ravel(), points.ravel(), side="right")
    local = flat.reshape(rows, k)
    if rows > 1:
        local -= np.arange(rows)[:, None] * k
    np.maximum(local, 0, out=local)
    return np.asarray(np.minimum(local, k - 1, out=local), dtype=np.int64)


def uniform_summary(logit: FloatArray, weight: FloatArray, slot: int) -> ModelEstimate:
    """The weighted summary for rows of equal weights: the quantile is the ``slot``-th
    smallest logit of each row."""
    risk = sigmoid(logit)
    weighted = weight * risk
    mean = weighted.sum(axis=1)
    weighted *= risk
    var = np.maximum(weighted.sum(axis=1) - mean * mean, 0.0)
    upper = sigmoid(np.sort(logit, axis=1)[:, slot])
    return ModelEstimate(mean=mean, variance=var, upper_quantile=upper)


def uniform_slot(k: int, quantile: float) -> int:
    """The sorted slot of the upper quantile under uniform weights (the first slot whose
    cumulative weight reaches the level)."""
    cumulative = np.cumsum(np.full((1, k), 1.0 / k), axis=1)
    return int(min(int((cumulative < quantile).sum()), k - 1))


def _summary_sorted(order: NDArray[np.int64], risk: FloatArray, weight: FloatArray,
                    quantile: float, out: FloatArray) -> None:
    n, k = risk.shape
    weighted = np.multiply(weight, risk)
    mean = np.add.reduce(weighted, axis=1, out=out[0])
    weighted *= risk
    var = np.add.reduce(weighted, axis=1, out=out[1])
    var -= mean * mean
    np.maximum(var, 0.0, out=var)
    rows = np.arange(n)
    order += rows[:, None] * k
    cumulative = weight.take(order)
    np.add.accumulate(cumulative, axis=1, out=cumulative)
    slot = np.add.reduce(cumulative < quantile, axis=1)
    np.minimum(slot, k - 1, out=slot)
    risk.take(order[rows, slot], out=out[2])


def reference_particle_update(pf: ParticleFilter, ids: Sequence[str], log_lr: FloatArray,
                              out: FloatArray) -> None:
    """``ParticleFilter.update`` in numpy, on ``pf``'s state and generator."""
    cfg = pf.cfg
    if ids is not pf.ids and tuple(ids) != pf.ids:
        pf._realign(ids)
    n, k = pf.logit.shape
    noise = standard_normal_into(pf.rng, np.empty(n * k)).reshape(n, k)  # the filter's draws
    bound = cfg.logit_bound
    z = np.multiply(pf.logit, pf.consts[P_KEEP])
    z += pf.consts[P_PULL]
    noise *= cfg.walk_std
    z += noise
    np.minimum(np.maximum(z, -bound, out=z), bound, out=z)
    lr_bound = cfg.log_likelihood_ratio_bound
    lr_flat = np.maximum(np.asarray(log_lr, dtype=float), -lr_bound)
    np.minimum(lr_flat, lr_bound, out=lr_flat)
    lr = lr_flat[:, None]
    inv_k = 1.0 / k
    if (pf.evidence_weight == 0.0 and math.isfinite(float(lr_flat.sum()))
            and not np.count_nonzero(pf.weight != inv_k)):
        w = pf.weight
        est = uniform_summary(z + lr, w, uniform_slot(k, pf.quantile))
        out[0], out[1], out[2] = est.mean, est.variance, est.upper_quantile
        pf.ess = np.full(n, pf.consts[P_ESS_UNIFORM])
    else:
        weight = pf.weight
        if not float(np.minimum.reduce(weight, axis=None, initial=1.0)) > 0.0:
            lost = ~(weight > 0.0).any(axis=1)
            if np.count_nonzero(lost):
                weight[lost] = inv_k
        shifted = z + lr
        order = shifted.argsort(axis=1)
        pair = np.empty((2, n, k))
        np.negative(z, out=pair[0])
        np.negative(shifted, out=pair[1])
        np.exp(pair, out=pair)
        pair += 1.0
        np.divide(1.0, pair, out=pair)
        factor = pair[0]
        factor *= np.expm1(lr)
        factor += 1.0
        if pf.evidence_weight != 1.0:
            np.power(factor, pf.evidence_weight, out=factor)
        w = np.multiply(weight, factor)
        w /= np.add.reduce(w, axis=1, keepdims=True)
        _summary_sorted(order, pair[1], w, pf.quantile, out)
        pf.ess = np.divide(1.0, np.add.reduce(w * w, axis=1))
    pf.logit, pf.weight = z, w
    pf.resampled = pf.ess < pf.consts[P_ESS_THRESHOLD]
    rows = pf.resampled.nonzero()[0]
    if rows.size:
        keep = reference_systematic_resample(w[rows], pf.rng)
        keep += (rows * k)[:, None]
        pf.logit[rows] = z.take(keep)
        pf.weight[rows] = inv_k


def reference_kalman_update(kf: KalmanRisk, ids: Sequence[str], measurement: FloatArray,
                            out: FloatArray) -> None:
    """``KalmanRisk.update_projected`` in numpy."""
    risk, var = kf.state(ids)
    prior = kf.base_rate - risk
    prior *= kf.cfg.mean_reversion
    prior += risk
    prior_var = var + kf.cfg.process_var
    post_var = np.divide(1.0, prior_var)
    post_var += kf.information
    np.divide(1.0, post_var, out=post_var)
    post = prior * kf.information
    np.subtract(measurement, post, out=post)
    post *= post_var
    post += prior
    out[0], out[1] = reference_censored_moments(post, post_var)
    upper = np.sqrt(post_var, out=out[2])
    upper *= kf.z_quantile
    upper += post
    np.minimum(np.maximum(upper, 0.0, out=upper), 1.0, out=upper)
    np.maximum(upper, out[0], out=upper)
    np.minimum(np.maximum(post, 0.0, out=post), 1.0, out=post)
    kf.ids, kf.risk, kf.var = tuple(ids), post, post_var


def reference_censored_moments(m: FloatArray, v: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean and variance of ``clip(X, 0, 1)``, ``X ~ N(m, v)``, in numpy with scipy's normal
    CDF (moments about ``m``, as the kernel; their closed form itself is tested against
    quadrature and Monte Carlo in ``test_kalman_moments.py``)."""
    s = np.sqrt(v)
    a, b = -m / s, (1.0 - m) / s
    cdf_a, tail_b = ndtr(a), ndtr(-b)
    pdf_a = np.exp(-0.5 * a * a) / np.sqrt(2.0 * np.pi)
    pdf_b = np.exp(-0.5 * b * b) / np.sqrt(2.0 * np.pi)
    first = a * cdf_a + b * tail_b + pdf_a - pdf_b
    second = a * a * cdf_a + b * b * tail_b + (1.0 - cdf_a - tail_b) + a * pdf_a - b * pdf_b
    mean = np.clip(m + s * first, 0.0, 1.0)
    var = np.clip(v * (second - first * first), 0.0, mean * (1.0 - mean))
    return mean, var


def reference_logistic(projected: FloatArray, design: FloatArray, z_quantile: float,
                       out: FloatArray) -> None:
    """The estimator's logistic member in numpy."""
    logit = projected[:, LOGISTIC]
    quad = projected[:, 3:] * design
    var = np.add.reduce(quad, axis=1)
    np.maximum(var, 0.0, out=var)
    both = out[::2]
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
    spread *= mean
    spread *= spread
    spread *= var
    np.maximum(upper, mean, out=upper)


def reference_calibrate_and_combine(maps: FloatArray, run: list[bool], stacked: FloatArray,
                                    weights: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The estimator's calibration maps (``maps``: (3, 2) ``[a, b]`` per member, applied to the
    members that ``run`` unless the identity) and ensemble in numpy: ``stacked`` calibrated in
    place; returns the clipped ensemble (mean, upper quantile) as (2, N) and its variance."""
    chosen = [k for k in range(3) if run[k] and not (maps[k, 0] == 1.0 and maps[k, 1] == 0.0)]
    if chosen:
        block = np.asarray(chosen, dtype=np.int64)
        scale, bias = maps[block, 0], maps[block, 1]
        raw = stacked[block, ::2]
        q = np.maximum(raw, PROB_FLOOR)
        np.minimum(q, 1.0 - PROB_FLOOR, out=q)
        mapped = np.log(q)
        mapped -= np.log1p(-q)
        mapped *= scale[:, None, None]
        mapped += bias[:, None, None]
        mapped *= 0.5
        np.tanh(mapped, out=mapped)
        mapped += 1.0
        mapped *= 0.5
        mean, q_mean = mapped[:, 0], q[:, 0]
        slope = scale[:, None] * mean
        slope *= 1.0 - mean
        denominator = 1.0 - q_mean
        denominator *= q_mean
        slope /= denominator
        slope *= slope
        slope *= stacked[block, 1]
        np.minimum(slope, mean * (1.0 - mean), out=slope)
        stacked[block, ::2] = mapped
        stacked[block, 1] = slope
    second = stacked[:, 0] * stacked[:, 0]
    second += stacked[:, 1]
    second *= weights[:, None]
    ends = stacked[:, ::2] * weights[:, None, None]
    total = ends[0] + ends[1]
    total += ends[2]
    np.maximum(total, 0.0, out=total)
    np.minimum(total, 1.0, out=total)
    var = second[0] + second[1]
    var += second[2]
    var -= total[0] * total[0]
    np.maximum(var, 0.0, out=var)
    np.minimum(var, total[0] * (1.0 - total[0]), out=var)
    return total, var


def reference_update(est: RiskEstimator, ids: tuple[str, ...], raw: FloatArray,
                     raw_particle: FloatArray | None = None) -> RiskEstimate:
    """``RiskEstimator._update`` in numpy, on ``est``'s state; ``raw_particle``, when given,
    a (3, N) array that receives the particle filter's estimate before its calibration map."""
    projection = est._projection
    design = np.empty((raw.shape[0], raw.shape[1] + 1))
    design[:, 0] = 1.0
    z = design[:, 1:]
    np.subtract(raw, projection.mean, out=z)
    z /= projection.std
    projected = design @ projection.matrix
    run = est._run
    stacked = np.zeros((3, 3, len(ids)))
    if run[0]:
        reference_particle_update(est.particle, ids, projected[:, PF], stacked[0])
    if run[1]:
        reference_kalman_update(est.kalman, ids, projected[:, KALMAN], stacked[1])
    if run[2]:
        reference_logistic(projected, design, est._z_quantile, stacked[2])
    if raw_particle is not None:
        raw_particle[...] = stacked[0]
    total, var = reference_calibrate_and_combine(
        np.asarray(est.params.member_calibration, dtype=float), run, stacked, est._weights)
    members = {MODEL_NAMES[k]: ModelEstimate(mean=stacked[k, 0], variance=stacked[k, 1],
                                             upper_quantile=stacked[k, 2])
               for k in range(3) if run[k]}
    return RiskEstimate(ids=ids, mean=total[0], variance=var, upper_quantile=total[1],
                        members=members, shield_statistic=est.cfg.ensemble.shield_statistic)

"""Particle filter over each vehicle's latent risk, vectorised over N vehicles x K particles.

State: logits ``z`` of the risk ``r = sigmoid(z)``, K particles per vehicle with weights.

* Transition: ``z' = z + theta (mu - z) + sigma eps``, a random walk in logit space with a
  weak pull to the prior's logit ``mu`` (theta = 0 is the pure walk), clipped to +-bound.
* Likelihood: the features are drawn from the conflict class with probability ``r``, so
  ``P(x | r) = r p1(x) + (1 - r) p0(x)`` which, relative to ``p0(x)``, is
  ``1 + r (lambda - 1)`` with ``lambda = p1(x) / p0(x)`` the likelihood ratio, from the
  clipped ``log lambda`` as ``1 + r expm1(log lambda)``; the weights are multiplied by it in
  linear space (it lies in [3e-4, e^30], so a normalised row cannot underflow).
* Systematic resampling of the vehicles whose effective sample size falls below
  ``ess_fraction * K``.

What :meth:`ParticleFilter.update` reports is the posterior of the conflict probability *now*,
given the current features too: a particle with risk ``r`` says that the current features came
from the conflict class with probability ``q = r lambda / (r lambda + 1 - r)``, i.e.
``logit q = logit r + log lambda``. Its posterior mean is ``P(conflict_t | x_1..t)``, the
quantity that labels can calibrate; :meth:`ParticleFilter.latent_estimate` summarises ``r``.
The prior's logit location is chosen so that the prior mean of ``r`` is the base rate.

All randomness comes from the one ``np.random.Generator`` given to the filter. The step's
arithmetic runs in compiled kernels (``_kernels_particle``); the draws and the argsort stay in
numpy, and the results equal the numpy version's (``tests/risk/reference_estimator.py``) bit
for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk._kernels_particle import (
    pf_predict,
    pf_resample,
    pf_weigh,
    systematic_indices,
)
from rarl_safe.risk.config import ParticleFilterConfig
from rarl_safe.risk.estimate import ModelEstimate, member_buffer
from rarl_safe.risk.tracking import realign

FloatArray = NDArray[np.float64]


def sigmoid(z: FloatArray) -> FloatArray:
    """Logistic function, without overflow warnings for large |z|."""
    return np.asarray(0.5 * (1.0 + np.tanh(0.5 * z)))


def _sigmoid_inplace(out: FloatArray) -> FloatArray:
    """:func:`sigmoid` of ``out``, written over it, as ``1 / (1 + exp(-z))``: ``exp`` costs a
    fraction of ``tanh`` and is accurate in relative terms for small risks too (the ``tanh``
    form loses them to cancellation below ~1e-16). Only for bounded ``|z|`` (the filter's
    logits and clipped log likelihood ratios: at most 38), where ``exp`` cannot overflow."""
    np.negative(out, out=out)
    np.exp(out, out=out)
    out += 1.0
    return np.asarray(np.divide(1.0, out, out=out))


def mixture_log_likelihood(risk: FloatArray, log_lr: FloatArray) -> FloatArray:
    """``log(1 + r (exp(log_lr) - 1))``, broadcast. As ``log1p(r expm1(log_lr))`` it is accurate
    for either sign of ``log_lr`` while ``1 + r expm1(log_lr) > 0``, i.e. for r in (0, 1)
    and the clipped ``|log_lr| <= 30``."""
    return np.asarray(np.log1p(risk * np.expm1(log_lr)))


_ROW_OFFSETS: dict[tuple[int, int], tuple[NDArray[np.int64], NDArray[np.int64]]] = {}


def _row_offsets(n: int, k: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """``arange(n)`` and ``arange(n)[:, None] * k`` (flat index of each row's first slot),
    cached per shape: they are the same every step."""
    got = _ROW_OFFSETS.get((n, k))
    if got is None:
        rows = np.arange(n)
        got = (rows, rows[:, None] * k)
        if len(_ROW_OFFSETS) > 256:  # shapes of a long run vary: keep the cache bounded
            _ROW_OFFSETS.clear()
        _ROW_OFFSETS[(n, k)] = got
    return got


def systematic_resample(weight: FloatArray, rng: np.random.Generator) -> NDArray[np.int64]:
    """(R, K) indices of the particles each row keeps, by systematic resampling (one uniform
    per row); weights must be normalised per row."""
    weight = np.ascontiguousarray(weight, dtype=float)
    if weight.ndim != 2 or weight.shape[1] < 1:
        raise ValueError(f"weight must be (rows, K >= 1), got shape {weight.shape}")
    rows = weight.shape[0]
    uniform = np.asarray(rng.random(rows), dtype=float)  # one per row
    return systematic_indices(weight, uniform)


class ParticleFilter:
    """Per-vehicle particle filters keyed by vehicle id."""

    def __init__(self, cfg: ParticleFilterConfig, prior_mean: float, quantile: float,
                 rng: np.random.Generator, evidence_weight: float = 1.0) -> None:
        if not 0.0 < prior_mean < 1.0:
            raise ValueError(f"prior_mean must lie in (0, 1), got {prior_mean}")
        if not (math.isfinite(evidence_weight) and evidence_weight >= 0.0):
            raise ValueError(f"evidence_weight must be finite and >= 0, got {evidence_weight}")
        self.cfg = cfg
        self.evidence_weight = evidence_weight
        """alpha: the per-step likelihood enters the weights as ``p(x | r)^alpha``."""
        self.rng = rng
        self.quantile = quantile
        theta = cfg.mean_reversion
        self.prior_logit_std = (cfg.prior_logit_std if cfg.prior_logit_std is not None
                                else cfg.walk_std / math.sqrt(1.0 - (1.0 - theta) ** 2))
        self.prior_logit = logit_normal_location(prior_mean, self.prior_logit_std,
                                                 cfg.logit_bound)
        k = cfg.n_particles
        self.ids: tuple[str, ...] = ()
        self.logit = np.zeros((0, k))
        self.weight = np.zeros((0, k))
        self.ess = np.zeros(0)
        """(N,) effective sample size of each vehicle after the last update, before resampling."""
        self.resampled = np.zeros(0, dtype=bool)
        """(N,) which vehicles were resampled in the last update."""
        # per-config constants of every step
        self._keep = 1.0 - theta
        self._pull = theta * self.prior_logit
        self._ess_threshold = cfg.ess_fraction * k
        self._slot_uniform = self._uniform_slot(k)
        self._ess_uniform = self._uniform_ess(k)
        self._noise_buffer: FloatArray | None = None
        self._shifted_buffers: tuple[FloatArray, FloatArray] | None = None

    def _draw_prior(self, rows: int) -> FloatArray:
        z = self.prior_logit + self.prior_logit_std * self.rng.standard_normal(
            (rows, self.cfg.n_particles))
        return np.asarray(np.clip(z, -self.cfg.logit_bound, self.cfg.logit_bound))

    def _realign(self, ids: Sequence[str]) -> None:
        kept_new, kept_old, fresh = realign(self.ids, ids)
        k = self.cfg.n_particles
        logit = np.empty((len(ids), k))
        weight = np.empty((len(ids), k))
        logit[kept_new] = self.logit[kept_old]
        weight[kept_new] = self.weight[kept_old]
        logit[fresh] = self._draw_prior(fresh.size)
        weight[fresh] = 1.0 / k
        self.ids, self.logit, self.weight = tuple(ids), logit, weight

    def _noise(self, n: int) -> FloatArray:
        """The (N, K) buffer of the step's normal draws, reused while N is unchanged (never
        part of the state)."""
        got = self._noise_buffer
        if got is None or got.shape[0] != n:
            got = np.empty((n, self.cfg.n_particles))
            self._noise_buffer = got
        return got

    def _scratch_shifted(self, n: int) -> tuple[FloatArray, FloatArray]:
        """(N, K) ``z + log lambda`` and (N,) clipped ``log lambda`` buffers, reused while N
        is unchanged (never part of the state)."""
        got = self._shifted_buffers
        if got is None or got[1].shape[0] != n:
            got = (np.empty((n, self.cfg.n_particles)), np.empty(n))
            self._shifted_buffers = got
        return got

    def update(self, ids: Sequence[str], log_lr: FloatArray,
               out: FloatArray | None = None) -> ModelEstimate:
        """One step: realign to ``ids``, predict, weight by ``log_lr`` (N,), estimate, resample.

        ``out``: an optional (3, N) array that receives the estimate's mean, variance and upper
        quantile (the estimate's arrays are then its rows)."""
        cfg = self.cfg
        if ids is not self.ids and tuple(ids) != self.ids:
            self._realign(ids)
        n, k = self.logit.shape
        noise = self._noise(n)
        self.rng.standard_normal(out=noise)  # the same draws as standard_normal((n, k))
        inv_k = 1.0 / k
        log_lr = np.asarray(log_lr, dtype=float)
        # the kernels do not check bounds: shapes are checked here
        if log_lr.shape != (n,):
            raise ValueError(f"log_lr must have shape ({n},) (one per vehicle), got "
                             f"{log_lr.shape}")
        out = member_buffer(out, n)
        z = np.empty((n, k))  # the new logits (state: a fresh array)
        shifted, lr = self._scratch_shifted(n)
        pf_predict(self.logit, noise, log_lr, self._keep, self._pull,
                   cfg.walk_std, cfg.logit_bound, cfg.log_likelihood_ratio_bound, z, shifted,
                   lr)
        if (self.evidence_weight == 0.0 and math.isfinite(float(lr.sum()))
                and not np.count_nonzero(self.weight != inv_k)):
            # alpha = 0 with uniform weights: the weights stay exactly 1/k (log, max, exp and
            # normalisation give 1/k back), so only the summary is computed
            w = self.weight
            uniform = uniform_summary(shifted, w, self._slot_uniform)
            out[0], out[1], out[2] = uniform.mean, uniform.variance, uniform.upper_quantile
            self.ess = np.full(n, self._ess_uniform)
            self.resampled = self.ess < self._ess_threshold
            count = int(np.count_nonzero(self.resampled))
        else:
            # numpy's argsort (sigmoid is monotone: sort the logits): tied logits, common at
            # the clip bound, keep numpy's order, so the quantile's cumulative sum is the same
            order = shifted.argsort(axis=1)
            w = np.empty((n, k))
            self.ess = np.empty(n)
            self.resampled = np.empty(n, dtype=bool)
            count = pf_weigh(self.weight, z, shifted, lr, order, self.evidence_weight,
                             self.quantile, self._ess_threshold, w, out, self.ess,
                             self.resampled)
        self.logit, self.weight = z, w
        if count:
            rows = self.resampled.nonzero()[0]
            pf_resample(z, w, rows, self.rng.random(count))  # one uniform per row
        return ModelEstimate(mean=out[0], variance=out[1], upper_quantile=out[2])

    def _uniform_slot(self, k: int) -> int:
        """The sorted slot of the upper quantile under uniform weights (as in
        :func:`weighted_summary`: the first slot whose cumulative weight reaches the level)."""
        cumulative = np.cumsum(np.full((1, k), 1.0 / k), axis=1)
        return int(min(int((cumulative < self.quantile).sum()), k - 1))

    def _uniform_ess(self, k: int) -> float:
        """``1 / sum w^2`` of a row of uniform weights, summed as the (N, K) rows are."""
        w = np.full((2, k), 1.0 / k)
        return float((1.0 / (w * w).sum(axis=1))[0])

    def latent_estimate(self) -> ModelEstimate:
        """Posterior mean, variance and upper quantile of the latent risk ``r`` per vehicle."""
        return weighted_summary(self.logit, self.weight, self.quantile)


def weighted_summary(logit: FloatArray, weight: FloatArray, quantile: float) -> ModelEstimate:
    """Mean, variance and upper quantile of ``sigmoid(logit)`` under per-row weights."""
    return _summary_over(np.array(logit, dtype=float), weight, quantile)


def _summary_over(risk: FloatArray, weight: FloatArray, quantile: float) -> ModelEstimate:
    """:func:`weighted_summary` of the logits ``risk``, writing their sigmoid over them."""
    order = risk.argsort(axis=1)  # sigmoid is monotone: sort the logits
    return _summary_sorted(order, _sigmoid_inplace(risk), weight, quantile)


def _summary_sorted(order: NDArray[np.int64], risk: FloatArray, weight: FloatArray,
                    quantile: float, work: FloatArray | None = None,
                    out: FloatArray | None = None) -> ModelEstimate:
    """The summary from the risks, the argsort of their logits per row (overwritten), an
    optional scratch array of their shape and an optional (3, N) output (mean, variance,
    upper quantile)."""
    n, k = risk.shape
    if out is None:
        out = np.empty((3, n))
    weighted = np.multiply(weight, risk, out=work)
    mean = np.add.reduce(weighted, axis=1, out=out[0])
    weighted *= risk
    var = np.add.reduce(weighted, axis=1, out=out[1])
    var -= mean * mean
    np.maximum(var, 0.0, out=var)
    rows, row_start = _row_offsets(n, k)
    order += row_start  # flat index of each row's particles in increasing order
    cumulative = weight.take(order)
    np.add.accumulate(cumulative, axis=1, out=cumulative)  # np.cumsum, in place
    # cumulative increases: the count below the level is the first slot that reaches it
    slot = np.add.reduce(cumulative < quantile, axis=1)
    np.minimum(slot, k - 1, out=slot)
    upper = risk.take(order[rows, slot], out=out[2])
    return ModelEstimate(mean=mean, variance=var, upper_quantile=upper)


def uniform_summary(logit: FloatArray, weight: FloatArray, slot: int) -> ModelEstimate:
    """:func:`weighted_summary` for rows of equal weights: the quantile is the ``slot``-th
    smallest logit of each row, whatever the order (no argsort, no cumulative sum)."""
    risk = sigmoid(logit)
    weighted = weight * risk
    mean = weighted.sum(axis=1)
    weighted *= risk
    var = np.maximum(weighted.sum(axis=1) - mean * mean, 0.0)
    upper = sigmoid(np.sort(logit, axis=1)[:, slot])
    return ModelEstimate(mean=mean, variance=var, upper_quantile=upper)


def logit_normal_location(mean: float, std: float, bound: float) -> float:
    """``mu`` with ``E[sigmoid(mu + std * eps)] = mean``, eps standard normal (bisection over
    Gauss-Hermite quadrature; the expectation increases in mu)."""
    nodes, weights = np.polynomial.hermite_e.hermegauss(48)
    weights = weights / weights.sum()
    low, high = -bound, bound
    for _ in range(60):
        mid = 0.5 * (low + high)
        if float(weights @ sigmoid(mid + std * nodes)) < mean:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)

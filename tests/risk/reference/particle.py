"""Particle filter over each vehicle's latent risk, vectorised over N vehicles x K particles.

State: logits ``z`` of the risk ``r = sigmoid(z)``, K particles per vehicle with weights.

* Transition: ``z' = z + theta (mu - z) + sigma eps``, a random walk in logit space with a
  weak pull to the prior's logit ``mu`` (theta = 0 is the pure walk), clipped to +-bound.
* Likelihood: the features are drawn from the conflict class with probability ``r``, so
  ``P(x | r) = r p1(x) + (1 - r) p0(x)`` which, relative to ``p0(x)``, is
  ``1 + r (lambda - 1)`` with ``lambda = p1(x) / p0(x)`` the likelihood ratio (evaluated in
  log space, stable for any lambda).
* Systematic resampling of the vehicles whose effective sample size falls below
  ``ess_fraction * K``.

What :meth:`ParticleFilter.update` reports is the posterior of the conflict probability *now*,
given the current features too: a particle with risk ``r`` says that the current features came
from the conflict class with probability ``q = r lambda / (r lambda + 1 - r)``, i.e.
``logit q = logit r + log lambda``. Its posterior mean is ``P(conflict_t | x_1..t)``, the
quantity that labels can calibrate; :meth:`ParticleFilter.latent_estimate` summarises ``r``.
The prior's logit location is chosen so that the prior mean of ``r`` is the base rate.

All randomness comes from the one ``np.random.Generator`` given to the filter.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import ParticleFilterConfig
from tests.risk.reference.estimate import ModelEstimate
from tests.risk.reference.tracking import realign

FloatArray = NDArray[np.float64]


def sigmoid(z: FloatArray) -> FloatArray:
    """Logistic function, without overflow warnings for large |z|."""
    return np.asarray(0.5 * (1.0 + np.tanh(0.5 * z)))


def mixture_log_likelihood(risk: FloatArray, log_lr: FloatArray) -> FloatArray:
    """``log(1 + r (exp(log_lr) - 1))``, broadcast. As ``log1p(r expm1(log_lr))`` it is accurate
    for either sign of ``log_lr`` while ``1 + r expm1(log_lr) > 0``, i.e. for r in (0, 1)
    and the clipped ``|log_lr| <= 30``."""
    return np.asarray(np.log1p(risk * np.expm1(log_lr)))


def systematic_resample(weight: FloatArray, rng: np.random.Generator) -> NDArray[np.int64]:
    """(R, K) indices of the particles each row keeps, by systematic resampling (one uniform
    per row); weights must be normalised per row."""
    rows, k = weight.shape
    cumulative = np.cumsum(weight, axis=1)
    cumulative[:, -1] = 1.0  # rounding must not leave the last slot unreachable
    offset = np.arange(rows, dtype=float).reshape(rows, 1)
    points = (rng.random((rows, 1)) + np.arange(k)[None, :]) / k + offset
    flat = np.searchsorted((cumulative + offset).ravel(), points.ravel(), side="right")
    local = flat.reshape(rows, k) - np.arange(rows)[:, None] * k
    return np.asarray(np.clip(local, 0, k - 1), dtype=np.int64)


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

    def update(self, ids: Sequence[str], log_lr: FloatArray) -> ModelEstimate:
        """One step: realign to ``ids``, predict, weight by ``log_lr`` (N,), estimate, resample."""
        cfg = self.cfg
        if tuple(ids) != self.ids:
            self._realign(ids)
        n, k = self.logit.shape
        noise = self.rng.standard_normal((n, k))
        theta = cfg.mean_reversion
        z = (1.0 - theta) * self.logit + (theta * self.prior_logit) + cfg.walk_std * noise
        np.clip(z, -cfg.logit_bound, cfg.logit_bound, out=z)
        bound = cfg.log_likelihood_ratio_bound
        lr = np.clip(np.asarray(log_lr, dtype=float), -bound, bound)[:, None]
        # Tempered weights; log-weights are renormalised by their row maximum, so the best
        # particle has weight 1 before normalisation and a row can never lose all its mass.
        lost = ~(self.weight > 0.0).any(axis=1)
        if lost.any():  # a row whose weights were all lost restarts from uniform weights
            self.weight[lost] = 1.0 / k
        with np.errstate(divide="ignore"):  # an underflowed weight stays 0
            log_w = np.log(self.weight) + self.evidence_weight * mixture_log_likelihood(
                sigmoid(z), lr)
        log_w -= log_w.max(axis=1, keepdims=True)
        w = np.exp(log_w)
        w /= w.sum(axis=1, keepdims=True)
        self.logit, self.weight = z, w
        estimate = weighted_summary(z + lr, w, self.quantile)
        self.ess = 1.0 / (w * w).sum(axis=1)
        self.resampled = self.ess < cfg.ess_fraction * k
        if self.resampled.any():
            rows = np.flatnonzero(self.resampled)
            keep = systematic_resample(w[rows], self.rng)
            self.logit[rows] = np.take_along_axis(z[rows], keep, axis=1)
            self.weight[rows] = 1.0 / k
        return estimate

    def latent_estimate(self) -> ModelEstimate:
        """Posterior mean, variance and upper quantile of the latent risk ``r`` per vehicle."""
        return weighted_summary(self.logit, self.weight, self.quantile)


def weighted_summary(logit: FloatArray, weight: FloatArray, quantile: float) -> ModelEstimate:
    """Mean, variance and upper quantile of ``sigmoid(logit)`` under per-row weights."""
    risk = sigmoid(logit)
    weighted = weight * risk
    mean = weighted.sum(axis=1)
    var = np.maximum((weighted * risk).sum(axis=1) - mean * mean, 0.0)
    n, k = logit.shape
    order = np.argsort(logit, axis=1)  # sigmoid is monotone: sort the logits
    rows = np.arange(n)
    cumulative = np.cumsum(weight[rows[:, None], order], axis=1)
    slot = np.minimum((cumulative < quantile).sum(axis=1), k - 1)
    upper = risk[rows, order[rows, slot]]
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

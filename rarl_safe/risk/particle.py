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

All randomness comes from the one ``np.random.Generator`` given to the filter: per step the
(N, K) normals of the transition (a compiled ziggurat on its bit generator's raw words,
``kernels.normal``: about two thirds of the cost of ``standard_normal`` at this size), then
one uniform per resampled row. The step's arithmetic runs in one compiled kernel
(``kernels.particle.pf_step``, also called inside the estimator's step) and the resampling in
a second one, only in steps that resample. The results equal the numpy version's
(``tests/risk/reference_estimator.py``) to rounding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import ParticleFilterConfig
from rarl_safe.risk.estimate import ModelEstimate, member_buffer
from rarl_safe.risk.kernels.normal import fill_normals, standard_normal_into
from rarl_safe.risk.kernels.particle import (
    P_ALPHA,
    P_BOUND,
    P_ESS_THRESHOLD,
    P_ESS_UNIFORM,
    P_KEEP,
    P_LR_BOUND,
    P_PULL,
    P_QUANTILE,
    P_SIZE,
    P_WALK_STD,
    pf_resample,
    pf_step,
    systematic_indices,
)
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
        self._noise = np.zeros((0, k))  # the step's normal draws, reused while N is unchanged
        self._noise_flat = self._noise.reshape(-1)
        # per-config constants of every step, packed for the kernel
        consts = np.zeros(P_SIZE)
        consts[P_KEEP] = 1.0 - theta
        consts[P_PULL] = theta * self.prior_logit
        consts[P_WALK_STD] = cfg.walk_std
        consts[P_BOUND] = cfg.logit_bound
        consts[P_LR_BOUND] = cfg.log_likelihood_ratio_bound
        consts[P_ALPHA] = evidence_weight
        consts[P_QUANTILE] = quantile
        consts[P_ESS_THRESHOLD] = cfg.ess_fraction * k
        consts[P_ESS_UNIFORM] = self._uniform_ess(k)
        self.consts = consts
        """The ``kernels.particle.P_*`` constants of :func:`pf_step`."""

    def _draw_prior(self, rows: int) -> FloatArray:
        z = standard_normal_into(self.rng, np.empty(rows * self.cfg.n_particles))
        z = self.prior_logit + self.prior_logit_std * z.reshape(rows, self.cfg.n_particles)
        return np.asarray(np.clip(z, -self.cfg.logit_bound, self.cfg.logit_bound))

    def _realign(self, ids: Sequence[str]) -> None:
        kept_new, kept_old, fresh = realign(self.ids, ids)
        n, k = len(ids), self.cfg.n_particles
        logit = np.empty((n, k))
        weight = np.empty((n, k))
        logit[kept_new] = self.logit[kept_old]
        weight[kept_new] = self.weight[kept_old]
        logit[fresh] = self._draw_prior(fresh.size)
        weight[fresh] = 1.0 / k
        self.ids, self.logit, self.weight = tuple(ids), logit, weight
        if self._noise.shape[0] != n:
            self._noise = np.empty((n, k))
            self._noise_flat = self._noise.reshape(-1)  # a view: the normals' one layout
            self.ess = np.zeros(n)
            self.resampled = np.zeros(n, dtype=bool)

    def follow(self, ids: Sequence[str]) -> None:
        """Realign the state to ``ids`` (``update`` and ``draw`` do when the ids change):
        vehicles that stay keep their particles, new ones draw their prior particles."""
        self._realign(ids)

    def draw(self, ids: Sequence[str]) -> FloatArray:
        """Realign the state to ``ids`` (when they changed; new vehicles draw their prior
        particles) and draw the step's (N, K) standard normals (``kernels.normal``) into
        the reused buffer it returns."""
        if ids is not self.ids and tuple(ids) != self.ids:
            self._realign(ids)
        fill_normals(self.rng, self._noise_flat)  # the filter's own contiguous buffer
        return self._noise

    def resample(self, count: int) -> None:
        """Systematic resampling of the ``count`` rows flagged in :attr:`resampled` (one
        uniform each, drawn only when some row resamples)."""
        if count:
            pf_resample(self.logit, self.weight, self.resampled,
                        self.rng.random(count))

    def update(self, ids: Sequence[str], log_lr: FloatArray,
               out: FloatArray | None = None) -> ModelEstimate:
        """One step: realign to ``ids``, predict, weight by ``log_lr`` (N,), estimate, resample.

        ``out``: an optional (3, N) array that receives the estimate's mean, variance and upper
        quantile (the estimate's arrays are then its rows)."""
        noise = self.draw(ids)
        n = noise.shape[0]
        log_lr = np.ascontiguousarray(log_lr, dtype=float)
        # the kernels do not check bounds: shapes are checked here
        if log_lr.shape != (n,):
            raise ValueError(f"log_lr must have shape ({n},) (one per vehicle), got "
                             f"{log_lr.shape}")
        out = member_buffer(out, n)
        self.resample(pf_step(self.consts, log_lr, self.logit, self.weight, noise,
                              out, self.ess, self.resampled))
        return ModelEstimate(mean=out[0], variance=out[1], upper_quantile=out[2])

    def _uniform_ess(self, k: int) -> float:
        """``1 / sum w^2`` of a row of uniform weights, summed as the (N, K) rows are."""
        w = np.full((2, k), 1.0 / k)
        return float((1.0 / (w * w).sum(axis=1))[0])

    def latent_estimate(self) -> ModelEstimate:
        """Posterior mean, variance and upper quantile of the latent risk ``r`` per vehicle."""
        return weighted_summary(self.logit, self.weight, self.quantile)


def weighted_summary(logit: FloatArray, weight: FloatArray, quantile: float) -> ModelEstimate:
    """Mean, variance and upper quantile of ``sigmoid(logit)`` under per-row weights (the
    quantile: the first slot, in increasing order, whose running weight reaches the level)."""
    risk = np.array(logit, dtype=float)
    n, k = risk.shape
    order = risk.argsort(axis=1)  # sigmoid is monotone: sort the logits
    _sigmoid_inplace(risk)
    weighted = np.multiply(weight, risk)
    mean = np.add.reduce(weighted, axis=1)
    weighted *= risk
    var = np.add.reduce(weighted, axis=1)
    var -= mean * mean
    np.maximum(var, 0.0, out=var)
    rows = np.arange(n)
    order += rows[:, None] * k  # flat index of each row's particles in increasing order
    cumulative = weight.take(order)
    np.add.accumulate(cumulative, axis=1, out=cumulative)  # np.cumsum, in place
    # cumulative increases: the count below the level is the first slot that reaches it
    slot = np.add.reduce(cumulative < quantile, axis=1)
    np.minimum(slot, k - 1, out=slot)
    return ModelEstimate(mean=mean, variance=var, upper_quantile=risk.take(order[rows, slot]))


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

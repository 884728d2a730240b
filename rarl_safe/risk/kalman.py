"""Kalman-style linear update of each vehicle's risk (seed eq. 4), keyed by vehicle id.

Measurement model on the standardised features: ``X_t = c + H r + v``, ``v ~ N(0, R / alpha)``
(``alpha``, the evidence weight, is fitted on whole sequences: consecutive steps are not
independent measurements), where ``c`` and ``c + H`` are the class means of label 0 and
label 1 and ``R`` is the pooled within-class covariance: under the mixture model of the
particle filter ``E[X | r] = c + H r`` exactly, so this is its linear-Gaussian
approximation. With a scalar state the gain is

    P^- = P + Q,   P = 1 / (1 / P^- + alpha H^T R^-1 H),   K_t = alpha P R^-1 H (a row),
    r_t = r^- + K_t (X_t - c - H r^-),    r^- = r_{t-1} + theta (base_rate - r_{t-1}).

The state keeps the posterior mean clipped to [0, 1]. The estimate is the Gaussian posterior
``N(r_t, P_t)`` censored to [0, 1] (``clip(X, 0, 1)``): its mean and variance are that
distribution's (closed form, ``kernels.estimator.censored_unit_moments``) and its upper
quantile is the clipped Gaussian quantile (raised to the mean where over 90 % of the mass sits
at 0 and the quantile would be 0, below the mean), so that mean, variance and quantile describe one
distribution on [0, 1] (a clipped mean next to the Gaussian variance did not: mean 0 with
variance 0.04 is impossible for a probability).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import KalmanConfig
from rarl_safe.risk.estimate import ModelEstimate, member_buffer, normal_quantile
from rarl_safe.risk.kernels.estimator import censored_moments, kalman_step
from rarl_safe.risk.params import RiskParams
from rarl_safe.risk.tracking import realign

FloatArray = NDArray[np.float64]


class KalmanRisk:
    """Scalar Kalman filters of the risk, one per vehicle id."""

    def __init__(self, cfg: KalmanConfig, params: RiskParams, quantile: float,
                 evidence_weight: float | None = None) -> None:
        self.cfg = cfg
        alpha = params.kalman_evidence_weight if evidence_weight is None else evidence_weight
        if not (np.isfinite(alpha) and alpha >= 0.0):
            raise ValueError(f"evidence_weight must be finite and >= 0, got {alpha}")
        self.base_rate = params.base_rate
        self.offset = params.class_means[0]
        self.slope = params.class_means[1] - params.class_means[0]
        # R / alpha: one step's measurement is worth alpha independent ones
        self.weighted_slope = alpha * np.linalg.solve(params.pooled_covariance, self.slope)
        self.information = float(self.slope @ self.weighted_slope)
        self.z_quantile = normal_quantile(quantile)
        self.ids: tuple[str, ...] = ()
        self.risk = np.zeros(0)
        self.var = np.zeros(0)

    def state(self, ids: Sequence[str]) -> tuple[FloatArray, FloatArray]:
        """The previous risk and variance realigned to ``ids`` (new vehicles: the prior)."""
        if ids is self.ids or tuple(ids) == self.ids:  # same vehicles: no realignment
            return self.risk, self.var
        kept_new, kept_old, fresh = realign(self.ids, ids)
        risk = np.empty(len(ids))
        var = np.empty(len(ids))
        risk[kept_new], var[kept_new] = self.risk[kept_old], self.var[kept_old]
        risk[fresh], var[fresh] = self.base_rate, self.cfg.initial_var
        return risk, var

    def update(self, ids: Sequence[str], standardised: FloatArray) -> ModelEstimate:
        """One step for the (N, F) standardised features of the vehicles ``ids``."""
        risk, var = self.state(ids)
        prior = risk + self.cfg.mean_reversion * (self.base_rate - risk)
        prior_var = var + self.cfg.process_var
        post_var = 1.0 / (1.0 / prior_var + self.information)
        innovation = standardised - self.offset - prior[:, None] * self.slope
        post = prior + post_var * (innovation @ self.weighted_slope)
        return self._finish(ids, post, post_var)

    def update_projected(self, ids: Sequence[str], measurement: FloatArray,
                         out: FloatArray | None = None) -> ModelEstimate:
        """:meth:`update` given ``measurement = (z - c) . (alpha R^-1 H)`` (N,) per vehicle,
        the part of the innovation term that does not depend on the prior (the estimator
        computes it with the other members' linear terms in one product). ``out``: an optional
        (3, N) array for the estimate's mean, variance and upper quantile."""
        risk, var = self.state(ids)
        n = risk.shape[0]
        measurement = np.asarray(measurement, dtype=float)
        if measurement.shape != (n,):  # the kernel does not check bounds
            raise ValueError(f"measurement must have shape ({n},), got {measurement.shape}")
        out = member_buffer(out, n)
        post, post_var = np.empty(n), np.empty(n)  # the new state (the estimate's are copies)
        kalman_step(risk, var, measurement, self.base_rate,
                    self.cfg.mean_reversion, self.cfg.process_var, self.information,
                    self.z_quantile, post, post_var, out)
        self.set_state(ids, post, post_var)
        return ModelEstimate(mean=out[0], variance=out[1], upper_quantile=out[2])

    def set_state(self, ids: Sequence[str], risk: FloatArray, var: FloatArray) -> None:
        """Take ``risk`` and ``var`` (N,) as the posterior of the vehicles ``ids``."""
        self.ids, self.risk, self.var = tuple(ids), risk, var

    def _finish(self, ids: Sequence[str], post: FloatArray, post_var: FloatArray,
                out: FloatArray | None = None) -> ModelEstimate:
        """The state (``post`` clipped to [0, 1] in place, ``post_var``) and the censored
        estimate of the unclipped posterior ``N(post, post_var)``."""
        if out is None:
            out = np.empty((3, post.shape[0]))
        censored_moments(post, post_var, out[0], out[1])
        upper = np.sqrt(post_var, out=out[2])
        upper *= self.z_quantile
        upper += post
        np.minimum(np.maximum(upper, out[0], out=upper), 1.0, out=upper)  # at least the mean
        np.minimum(np.maximum(post, 0.0, out=post), 1.0, out=post)
        self.ids, self.risk, self.var = tuple(ids), post, post_var
        return ModelEstimate(mean=out[0], variance=out[1], upper_quantile=upper)

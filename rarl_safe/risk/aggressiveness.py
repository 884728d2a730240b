"""Online Bayesian estimate of each human driver's IDM parameters, from its accelerations.

Each human vehicle (by id) carries a posterior over a grid of IDM parameters
``(T, a_max, v0)`` (desired time headway, maximum acceleration, desired speed; ``b`` and
``s0`` fixed). The acceleration SUMO reports at step t was decided from the state at step
t - 1, so it is compared with the IDM prediction from the *previous* state of the same
vehicle:

    log p_t(theta) = (1 - f) log p_{t-1}(theta) - (a_t - IDM(x_{t-1}; theta))^2 / (2 sigma^2)

normalised over the grid. ``f`` (forgetting) keeps tracking a changing driver. The
aggressiveness score is the posterior mean of ``(a_max normalised + (1 - T normalised)) / 2``
in [0, 1]: 1 = hardest accelerating, shortest headway on the grid; a new driver scores the
prior mean, 0.5 on a symmetric grid.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import AggressivenessConfig
from rarl_safe.risk.tracking import realign

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Harder braking than this is never predicted [m/s^2] (SUMO's default emergencyDecel).
EMERGENCY_DECEL_MPS2 = 9.0


def _normalised(values: FloatArray) -> FloatArray:
    return (values - values.min()) / (values.max() - values.min())


class AggressivenessTracker:
    """Grid posteriors over IDM parameters, one per human vehicle id."""

    def __init__(self, cfg: AggressivenessConfig) -> None:
        self.cfg = cfg
        headway, accel, speed = np.meshgrid(
            np.asarray(cfg.time_headway_grid_s), np.asarray(cfg.max_accel_grid_mps2),
            np.asarray(cfg.desired_speed_grid_mps), indexing="ij")
        self.grid_headway_s = headway.ravel()
        self.grid_max_accel_mps2 = accel.ravel()
        self.grid_desired_speed_mps = speed.ravel()
        self.grid_score = 0.5 * (_normalised(self.grid_max_accel_mps2)
                                 + 1.0 - _normalised(self.grid_headway_s))
        size = self.grid_score.size
        # per-grid constants of the IDM prediction, (1, G) rows
        self._desired_speed_row = self.grid_desired_speed_mps[None, :]
        self._headway_row = self.grid_headway_s[None, :]
        self._max_accel_row = self.grid_max_accel_mps2[None, :]
        self._brake_denominator = 2.0 * np.sqrt(self._max_accel_row * cfg.comfortable_decel_mps2)
        self._log_uniform = -np.log(size)
        self._prior_score = float((np.exp(np.full((1, size), self._log_uniform))
                                   @ self.grid_score)[0])
        self.ids: tuple[str, ...] = ()
        self.log_posterior = np.zeros((0, size))
        # The previous step's state of each tracked vehicle: what its reported accel answered.
        self._prev_speed_mps = np.zeros(0)
        self._prev_closing_mps = np.zeros(0)
        self._prev_gap_m = np.zeros(0)
        self._prev_has_leader = np.zeros(0, dtype=bool)

    def predicted_accel_mps2(self, speed_mps: FloatArray, closing_mps: FloatArray,
                             gap_m: FloatArray, has_leader: BoolArray) -> FloatArray:
        """(H, G) IDM acceleration of H vehicles under each of the G grid parameters."""
        v = speed_mps[:, None]
        ratio = v / self._desired_speed_row
        ratio *= ratio
        ratio *= ratio  # (v / v0)^4 by two squarings: a fraction of the cost of a power
        free = np.subtract(1.0, ratio, out=ratio)
        # the IDM's interaction term, in place (the same operations in the same order)
        term = v * self._headway_row
        term += (v * closing_mps[:, None]) / self._brake_denominator
        np.maximum(0.0, term, out=term)
        term += self.cfg.standstill_gap_m  # desired gap
        term /= np.maximum(gap_m, 0.1)[:, None]
        term *= term
        term *= has_leader[:, None]  # x * 0 = 0 exactly: no leader, no interaction
        free -= term
        free *= self._max_accel_row
        return np.maximum(free, -EMERGENCY_DECEL_MPS2, out=free)

    def update(self, ids: Sequence[str], speed_mps: FloatArray, accel_mps2: FloatArray,
               closing_mps: FloatArray, gap_m: FloatArray, has_leader: BoolArray) -> FloatArray:
        """Absorb one step of H human vehicles; return their (H,) aggressiveness scores.

        ``closing_mps`` = own speed - leader speed and ``gap_m`` describe the vehicle's closest
        vehicle leader where ``has_leader`` (ignored elsewhere).
        """
        ids = tuple(ids)
        size = self.grid_score.size
        if ids == self.ids:  # the same humans as last step: no realignment
            log_post, score = self._absorb(self.log_posterior, self._prev_speed_mps,
                                           self._prev_closing_mps, self._prev_gap_m,
                                           self._prev_has_leader, accel_mps2)
        else:
            kept_new, kept_old, fresh = realign(self.ids, ids)
            log_post = np.empty((len(ids), size))
            score = np.empty(len(ids))
            log_post[fresh] = self._log_uniform
            score[fresh] = self._prior_score
            if kept_new.size:
                log_post[kept_new], score[kept_new] = self._absorb(
                    self.log_posterior[kept_old], self._prev_speed_mps[kept_old],
                    self._prev_closing_mps[kept_old], self._prev_gap_m[kept_old],
                    self._prev_has_leader[kept_old], accel_mps2[kept_new])
        self.ids = ids
        self.log_posterior = log_post
        has = np.array(has_leader, dtype=bool)
        self._prev_speed_mps = np.array(speed_mps, dtype=float)
        self._prev_closing_mps = np.where(has, closing_mps, 0.0)
        self._prev_gap_m = np.where(has, gap_m, 1.0)
        self._prev_has_leader = has
        return score

    def _absorb(self, log_prior: FloatArray, speed_mps: FloatArray, closing_mps: FloatArray,
                gap_m: FloatArray, has_leader: BoolArray, accel_mps2: FloatArray,
                ) -> tuple[FloatArray, FloatArray]:
        """(H, G) normalised log-posterior after one observed acceleration per vehicle, and
        the (H,) scores under it (:meth:`scores`, from the same exponentials: the posterior is
        ``exp(u) / sum exp(u)`` of the max-shifted log-posterior ``u``)."""
        pred = self.predicted_accel_mps2(speed_mps, closing_mps, gap_m, has_leader)
        resid = np.subtract(accel_mps2[:, None], pred, out=pred)
        resid /= self.cfg.accel_noise_mps2
        resid *= resid
        resid *= 0.5
        updated = (1.0 - self.cfg.forgetting) * log_prior
        updated -= resid
        updated -= np.maximum.reduce(updated, axis=1, keepdims=True)
        unnormalised = np.exp(updated)
        total = np.add.reduce(unnormalised, axis=1)
        updated -= np.log(total)[:, None]
        score = unnormalised @ self.grid_score
        score /= total
        return updated, score

    def posterior(self) -> FloatArray:
        """(H, G) posterior probabilities of the tracked vehicles over the grid."""
        return np.exp(self.log_posterior)

    def scores(self) -> FloatArray:
        """(H,) posterior mean aggressiveness of the tracked vehicles, in [0, 1]."""
        return np.asarray(self.posterior() @ self.grid_score, dtype=float)

    def mean_parameters(self) -> dict[str, FloatArray]:
        """(H,) posterior means of T [s], a_max [m/s^2] and v0 [m/s] of the tracked vehicles."""
        post = self.posterior()
        return {"time_headway_s": post @ self.grid_headway_s,
                "max_accel_mps2": post @ self.grid_max_accel_mps2,
                "desired_speed_mps": post @ self.grid_desired_speed_mps}

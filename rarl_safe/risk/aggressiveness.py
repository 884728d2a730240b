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

from rarl_safe.risk._kernels_features import (
    EMERGENCY_DECEL_MPS2,
    idm_log_posterior_kernel,
    idm_predict_kernel,
    previous_state_kernel,
)
from rarl_safe.risk.config import AggressivenessConfig
from rarl_safe.risk.tracking import realign

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["EMERGENCY_DECEL_MPS2", "AggressivenessTracker"]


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
        # (4, G) the kernels' grid: desired speed, headway, maximum acceleration and the
        # IDM's brake denominator 2 sqrt(a_max b)
        self._idm_grid = np.stack([
            self.grid_desired_speed_mps, self.grid_headway_s, self.grid_max_accel_mps2,
            2.0 * np.sqrt(self.grid_max_accel_mps2 * cfg.comfortable_decel_mps2)])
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
        out = np.empty((len(speed_mps), self.grid_score.size))
        idm_predict_kernel(np.asarray(speed_mps, dtype=float),
                           np.asarray(closing_mps, dtype=float), np.asarray(gap_m, dtype=float),
                           np.asarray(has_leader, dtype=bool), self._idm_grid,
                           self.cfg.standstill_gap_m, out)
        return out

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
        prev = np.empty((3, len(ids)))  # speed, closing speed (0) and gap (1 m) without leader
        has = np.empty(len(ids), dtype=np.bool_)
        previous_state_kernel(np.asarray(speed_mps, dtype=float),
                              np.asarray(closing_mps, dtype=float),
                              np.asarray(gap_m, dtype=float), np.asarray(has_leader, dtype=bool),
                              prev, has)
        self._prev_speed_mps, self._prev_closing_mps, self._prev_gap_m = prev
        self._prev_has_leader = has
        return score

    def _absorb(self, log_prior: FloatArray, speed_mps: FloatArray, closing_mps: FloatArray,
                gap_m: FloatArray, has_leader: BoolArray, accel_mps2: FloatArray,
                ) -> tuple[FloatArray, FloatArray]:
        """(H, G) normalised log-posterior after one observed acceleration per vehicle, and
        the (H,) scores under it (:meth:`scores`, from the same exponentials: the posterior is
        ``exp(u) / sum exp(u)`` of the max-shifted log-posterior ``u``)."""
        # everything but the score's matrix-vector product in one compiled loop (its exp and
        # log are the C library's, as numpy's are on this machine: tests/risk compare the two)
        updated = np.empty(log_prior.shape)
        unnormalised = np.empty(log_prior.shape)
        total = np.empty(log_prior.shape[0])
        cfg = self.cfg
        idm_log_posterior_kernel(log_prior, speed_mps, closing_mps, gap_m, has_leader,
                                 accel_mps2, self._idm_grid, cfg.standstill_gap_m,
                                 cfg.accel_noise_mps2, cfg.forgetting, updated, unnormalised,
                                 total)
        score = unnormalised @ self.grid_score  # BLAS's summation order, as recorded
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

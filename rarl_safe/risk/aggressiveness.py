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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import AggressivenessConfig
from rarl_safe.risk.kernels.idm import (
    EMERGENCY_DECEL_MPS2,
    PREV_CLOSING,
    PREV_GAP,
    PREV_HAS,
    PREV_SPEED,
    SCORE,
    STATE_EXTRA,
    idm_predict_kernel,
    pack_idm,
    tracker_update_kernel,
)

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

__all__ = ["EMERGENCY_DECEL_MPS2", "AggressivenessTracker"]


def _normalised(values: FloatArray) -> FloatArray:
    return (values - values.min()) / (values.max() - values.min())


def _vectors(h: int, **arrays: NDArray[Any]) -> list[NDArray[Any]]:
    """The arrays as contiguous (h,) float64 vectors (bool for ``has_leader``); the kernels do
    not check bounds, so a wrong length raises ``ValueError`` naming the array."""
    out = []
    for name, values in arrays.items():
        arr = np.asarray(values, dtype=bool if name == "has_leader" else float, order="C")
        if arr.shape != (h,):
            raise ValueError(f"{name} must have shape ({h},), got {arr.shape}")
        out.append(arr)
    return out


class AggressivenessTracker:
    """Grid posteriors over IDM parameters, one per human vehicle id.

    The state of step t is one fresh (H, G + 5) array (``kernels.idm``: the log-posteriors,
    then what each vehicle's next acceleration answers, then its score), never written after
    its step: :attr:`log_posterior` of one step stays valid after the next.
    """

    def __init__(self, cfg: AggressivenessConfig) -> None:
        self.cfg = cfg
        headway_axis = np.asarray(cfg.time_headway_grid_s, dtype=float)
        accel_axis = np.asarray(cfg.max_accel_grid_mps2, dtype=float)
        speed_axis = np.asarray(cfg.desired_speed_grid_mps, dtype=float)
        headway, accel, speed = np.meshgrid(headway_axis, accel_axis, speed_axis,
                                            indexing="ij")
        self.grid_headway_s = headway.ravel()
        self.grid_max_accel_mps2 = accel.ravel()
        self.grid_desired_speed_mps = speed.ravel()
        self.grid_score = 0.5 * (_normalised(self.grid_max_accel_mps2)
                                 + 1.0 - _normalised(self.grid_headway_s))
        size = self.grid_score.size
        self._log_uniform = -np.log(size)
        self._prior_score = float((np.exp(np.full((1, size), self._log_uniform))
                                   @ self.grid_score)[0])
        self.constants = pack_idm(headway_axis, accel_axis, speed_axis,
                                  cfg.comfortable_decel_mps2, cfg.standstill_gap_m,
                                  cfg.accel_noise_mps2, cfg.forgetting,
                                  float(self._log_uniform), self._prior_score, self.grid_score)
        """The kernels' constants (``kernels.idm.pack_idm``): the grid's axes (a product grid,
        desired speed fastest), the scalars of ``cfg`` and the grid's scores."""
        self._n_grid = size
        self.ids: tuple[str, ...] = ()
        self.state = np.zeros((0, size + STATE_EXTRA))
        """(H, G + 5) the kernels' state of the tracked vehicles (:attr:`ids`); replaced, never
        written, by each step."""
        self._identity = np.zeros(0, dtype=np.int64)

    @property
    def log_posterior(self) -> FloatArray:
        """(H, G) normalised log-posteriors of the tracked vehicles (:attr:`ids`)."""
        return self.state[:, :self._n_grid]

    @property
    def previous_state(self) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
        """(H,) speed, closing speed (0 without a leader), gap (1 m without one) and whether
        it has a leader, of each tracked vehicle's last step: what its next reported
        acceleration answers."""
        g = self._n_grid
        s = self.state
        return (s[:, g + PREV_SPEED], s[:, g + PREV_CLOSING], s[:, g + PREV_GAP],
                s[:, g + PREV_HAS] != 0.0)

    def source_rows(self, ids: tuple[str, ...]) -> IntArray:
        """(H,) each of ``ids``' row in the current state, -1 where it is new (a vehicle that
        left and came back starts afresh: nothing was observed meanwhile)."""
        if ids == self.ids:
            if self._identity.size != len(ids):
                self._identity = np.arange(len(ids), dtype=np.int64)
            return self._identity
        old_row = {vid: i for i, vid in enumerate(self.ids)}
        return np.array([old_row.get(vid, -1) for vid in ids], dtype=np.int64)

    def commit(self, ids: tuple[str, ...], state: FloatArray) -> None:
        """Make ``state`` (a fresh (H, G + 5) array from the kernels) the tracker's state of
        the vehicles ``ids``."""
        self.ids = ids
        self.state = state

    def new_state(self, n: int) -> FloatArray:
        """An uninitialised state array for ``n`` vehicles."""
        return np.empty((n, self._n_grid + STATE_EXTRA))

    def predicted_accel_mps2(self, speed_mps: FloatArray, closing_mps: FloatArray,
                             gap_m: FloatArray, has_leader: BoolArray) -> FloatArray:
        """(H, G) IDM acceleration of H vehicles under each of the G grid parameters."""
        h = len(speed_mps)
        speed, closing, gap, has = _vectors(h, speed_mps=speed_mps, closing_mps=closing_mps,
                                            gap_m=gap_m, has_leader=has_leader)
        out = np.empty((h, self._n_grid))
        idm_predict_kernel(speed, closing, gap, has, self.constants, out)
        return out

    def update(self, ids: Sequence[str], speed_mps: FloatArray, accel_mps2: FloatArray,
               closing_mps: FloatArray, gap_m: FloatArray, has_leader: BoolArray) -> FloatArray:
        """Absorb one step of H human vehicles; return their (H,) aggressiveness scores.

        ``closing_mps`` = own speed - leader speed and ``gap_m`` describe the vehicle's closest
        vehicle leader where ``has_leader`` (ignored elsewhere). A new id starts from the
        uniform prior (its score is the prior mean); the others absorb ``accel_mps2`` against
        the IDM prediction from their previous step's state.
        """
        ids = tuple(ids)
        h = len(ids)
        speed, accel, closing, gap, has = _vectors(
            h, speed_mps=speed_mps, accel_mps2=accel_mps2, closing_mps=closing_mps, gap_m=gap_m,
            has_leader=has_leader)
        state = self.new_state(h)
        tracker_update_kernel(self.state, self.source_rows(ids), speed, accel, closing, gap,
                              has, self.constants, state)
        self.commit(ids, state)
        return state[:, self._n_grid + SCORE].copy()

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

"""The estimator's per-step constants for its one compiled call (``RiskEstimator._update``,
``kernels.estimator.estimator_step``).

Every linear function of the standardised features ``z`` that the members read (the particle
filter's tempered log likelihood ratio, the Kalman update's weighted measurement, the logistic
model's calibrated logit and the first factor of its variance's quadratic form) is one column
of one matrix (:class:`Projection`), so a step computes ``[1, z] @ matrix`` once for all
members. :func:`pack_estimator` lays that matrix, the standardisation and every scalar the
kernel reads into two contiguous arrays at construction, so that a step passes two arrays, not
twenty scalars (a compiled call costs ~0.1 us per argument). The results are those of
``params.log_likelihood_ratio``, ``KalmanRisk.update``, ``logistic_estimate``, ``calibrate``
and ``combine_weighted`` up to rounding (``tests/risk/test_fused.py``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.calibration import PROB_FLOOR
from rarl_safe.risk.kalman import KalmanRisk
from rarl_safe.risk.kernels.estimator import (
    E_FLOOR,
    E_KF_BASE,
    E_KF_INFORMATION,
    E_KF_PROCESS_VAR,
    E_KF_REVERSION,
    E_KF_Z,
    E_LOGISTIC_Z,
    E_MAP_BIAS,
    E_MAP_SCALE,
    E_MAPPED,
    E_RUN,
    E_SIZE,
    E_WEIGHT,
)
from rarl_safe.risk.params import RiskParams

FloatArray = NDArray[np.float64]
PF, KALMAN, LOGISTIC = 0, 1, 2
"""Columns of the projection (and member order, as in ``MODEL_NAMES``)."""


class Projection:
    """``[1, z] @ matrix``: the members' linear terms of the standardised features ``z``."""

    def __init__(self, params: RiskParams, kalman_weighted_slope: FloatArray,
                 kalman_offset: FloatArray) -> None:
        n_features = params.feature_mean.shape[0]
        self.mean, self.std = params.feature_mean, params.feature_std
        matrix = np.zeros((n_features + 1, 3 + n_features + 1))
        # particle filter: scale * (z - midpoint) . direction + bias
        direction = params.lda_direction
        midpoint = 0.5 * (params.class_means[0] + params.class_means[1])
        matrix[0, PF] = params.llr_bias - params.llr_scale * float(midpoint @ direction)
        matrix[1:, PF] = params.llr_scale * direction
        # Kalman: (z - c) . (alpha R^-1 H); the update subtracts prior * H . (alpha R^-1 H)
        matrix[0, KALMAN] = -float(kalman_offset @ kalman_weighted_slope)
        matrix[1:, KALMAN] = kalman_weighted_slope
        # logistic: a * ([1, z] . coef) + b, and a^2 [1, z] Cov [1, z]^T (first factor)
        a = params.platt_scale
        matrix[:, LOGISTIC] = a * params.logistic_coef
        matrix[0, LOGISTIC] += params.platt_bias
        matrix[:, 3:] = (a * a) * params.logistic_covariance
        self.matrix = matrix
        """(F + 1, 3 + F + 1): log LR, Kalman measurement, logistic logit, covariance factor."""

    def tables(self) -> FloatArray:
        """The kernel's (F + 1 + 2, 3 + F + 1) table: ``matrix``, then ``[0, feature mean]``
        and ``[1, feature std]`` (padded with 1: never read)."""
        width, columns = self.matrix.shape
        tables = np.ones((width + 2, columns))
        tables[:width] = self.matrix
        tables[width, 0] = 0.0
        tables[width, 1:width] = self.mean
        tables[width + 1, 1:width] = self.std
        return tables


def pack_estimator(kalman: KalmanRisk, logistic_z: float, maps: FloatArray,
                   run: list[bool], weights: FloatArray) -> FloatArray:
    """The ``kernels.estimator.E_*`` constants: the Kalman update's, the logistic member's
    quantile factor ``logistic_z``, the members' (3, 2) calibration ``maps`` ``[a, b]``
    (applied to the members that ``run`` unless the identity), the run flags and the
    normalised ensemble ``weights`` (3,)."""
    maps = np.asarray(maps, dtype=float)
    if maps.shape != (3, 2) or np.shape(weights) != (3,) or len(run) != 3:
        raise ValueError(f"maps must be (3, 2), weights (3,) and run 3 flags, got "
                         f"{maps.shape}, {np.shape(weights)} and {len(run)}")
    c = np.zeros(E_SIZE)
    c[E_KF_BASE] = kalman.base_rate
    c[E_KF_REVERSION] = kalman.cfg.mean_reversion
    c[E_KF_PROCESS_VAR] = kalman.cfg.process_var
    c[E_KF_INFORMATION] = kalman.information
    c[E_KF_Z] = kalman.z_quantile
    c[E_LOGISTIC_Z] = logistic_z
    c[E_FLOOR] = PROB_FLOOR
    for k in range(3):
        c[E_RUN + k] = float(run[k])
        c[E_WEIGHT + k] = weights[k]
        c[E_MAP_SCALE + k], c[E_MAP_BIAS + k] = maps[k]
        identity = maps[k, 0] == 1.0 and maps[k, 1] == 0.0
        c[E_MAPPED + k] = float(run[k] and not identity)
    return c

"""Compiled (numba) kernels of the humans' IDM posterior (``aggressiveness.py``), also called
from the fused feature kernel (``kernels.features.extract_kernel``).

The IDM grid is a product grid (headways x maximum accelerations x desired speeds, the
desired speed fastest), so the free-road term ``(v / v0)^4`` is computed once per desired
speed and the interaction term once per (headway, maximum acceleration): the same operations
on the same values as per grid point, with a fraction of the divisions.

The constants of one ``AggressivenessConfig`` travel as one float64 array (:func:`pack_idm`);
a tracker's state is one (H, ``G + 5``) array per step: row h holds the normalised
log-posterior over the G grid points, then the state the vehicle's next acceleration answers
(speed, closing speed, gap, whether it has a leader: columns ``G + PREV_SPEED`` ...) and the
score of this step (``G + SCORE``).

Sums: the posterior's normaliser is numpy's pairwise sum (``kernels.sum``), as in the
reference (a last-bit change there could move a log-posterior near 0 by much more than its
relative 1e-12); the score's weighted sum is a plain loop with four partial sums (the
reference's BLAS product differs in the last bits).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from rarl_safe.risk.kernels.sum import pairwise_sum

FloatArray = NDArray[np.float64]

__all__ = ["EMERGENCY_DECEL_MPS2", "LOG_MIN_NORMAL", "PREV_CLOSING", "PREV_GAP", "PREV_HAS",
           "PREV_SPEED", "SCORE", "STATE_EXTRA", "idm_predict_kernel", "pack_idm",
           "tracker_update_kernel", "update_humans"]

#: Harder braking than this is never predicted [m/s^2] (SUMO's default emergencyDecel).
EMERGENCY_DECEL_MPS2 = 9.0

# layout of the packed constants: sizes, scalars, then the axes and the grid's scores
_NT, _NA, _NV, _S0, _NOISE, _KEEP, _LOG_UNIFORM, _PRIOR_SCORE, _HEAD = range(9)
# state columns after the G log-posterior values
PREV_SPEED, PREV_CLOSING, PREV_GAP, PREV_HAS, SCORE = range(5)
STATE_EXTRA = 5
LOG_MIN_NORMAL = -708.3964185322641
"""log(2^-1022): exp of anything smaller is subnormal or 0."""


def pack_idm(headway_s: FloatArray, max_accel_mps2: FloatArray, desired_speed_mps: FloatArray,
             comfortable_decel_mps2: float, standstill_gap_m: float, accel_noise_mps2: float,
             forgetting: float, log_uniform: float, prior_score: float,
             grid_score: FloatArray) -> FloatArray:
    """The kernels' constants of one grid: sizes, ``s0``, the noise, ``1 - forgetting``, the
    uniform log-prior and its score, then headways, maximum accelerations, the IDM brake
    denominators ``2 sqrt(a_max b)``, desired speeds and the (G,) grid scores."""
    head = [len(headway_s), len(max_accel_mps2), len(desired_speed_mps), standstill_gap_m,
            accel_noise_mps2, 1.0 - forgetting, log_uniform, prior_score]
    brake = 2.0 * np.sqrt(max_accel_mps2 * comfortable_decel_mps2)
    return np.concatenate([np.asarray(head, dtype=float), headway_s, max_accel_mps2, brake,
                           desired_speed_mps, grid_score])


@njit(cache=True)
def _dot(a: Any, b: Any) -> float:  # pragma: no cover - compiled
    """``sum_k a[k] b[k]`` with four partial sums (independent chains: a quarter of the
    latency of one running sum; the order differs from BLAS's in the last bits)."""
    m = a.shape[0]
    m4 = m - m % 4
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    for k in range(0, m4, 4):
        s0 += a[k] * b[k]
        s1 += a[k + 1] * b[k + 1]
        s2 += a[k + 2] * b[k + 2]
        s3 += a[k + 3] * b[k + 3]
    for k in range(m4, m):
        s0 += a[k] * b[k]
    return (s0 + s1) + (s2 + s3)


@njit(cache=True)
def _predict_row(v: float, closing: float, gap: float, has: bool, idm: Any, base: Any,
                 inter: Any, row: Any) -> None:  # pragma: no cover - compiled
    """(G,) IDM accelerations at speed ``v`` (closing speed and gap of the leader where
    ``has``) under every grid point, into ``row``; ``base``, ``inter``: (n_v,) and
    (n_T n_a,) scratch."""
    n_t, n_a, n_v = int(idm[_NT]), int(idm[_NA]), int(idm[_NV])
    headway = idm[_HEAD:_HEAD + n_t]
    accel = idm[_HEAD + n_t:_HEAD + n_t + n_a]
    brake = idm[_HEAD + n_t + n_a:_HEAD + n_t + 2 * n_a]
    speed0 = idm[_HEAD + n_t + 2 * n_a:_HEAD + n_t + 2 * n_a + n_v]
    for s in range(n_v):
        ratio = v / speed0[s]
        ratio *= ratio
        ratio *= ratio  # (v / v0)^4 by two squarings
        base[s] = 1.0 - ratio
    if has:
        v_closing = v * closing
        gap_floor = 0.1 if gap < 0.1 else gap
        for t in range(n_t):
            v_headway = v * headway[t]
            for a in range(n_a):
                term = v_headway + v_closing / brake[a]
                if term <= 0.0:  # the reference's maximum(0, term): 0 on a tie
                    term = 0.0
                term += idm[_S0]
                term /= gap_floor
                term *= term
                inter[t * n_a + a] = term
    g = 0
    for t in range(n_t):
        for a in range(n_a):
            term = inter[t * n_a + a]
            for s in range(n_v):
                free = base[s]
                if has:  # the reference multiplied the term by 0 without a leader
                    free -= term
                free *= accel[a]
                row[g] = -EMERGENCY_DECEL_MPS2 if free < -EMERGENCY_DECEL_MPS2 else free
                g += 1


@njit(cache=True)
def update_humans(old_state: Any, source: Any, rows: Any, speed: Any, accel: Any,
                  closing: Any, gap: Any, has_leader: Any, idm: Any,
                  state: Any) -> None:  # pragma: no cover - compiled
    """One step of H humans into ``state`` (H, G + 5): human h is vehicle ``rows[h]`` of the
    per-vehicle arrays and row ``source[h]`` of ``old_state`` (-1: new, the uniform prior);
    a tracked one absorbs its reported acceleration against the IDM prediction from its
    previous state. ``closing``/``gap`` describe the closest vehicle leader where
    ``has_leader``."""
    n_grid = int(idm[_NT]) * int(idm[_NA]) * int(idm[_NV])
    grid_score = idm[idm.shape[0] - n_grid:]
    keep, noise = idm[_KEEP], idm[_NOISE]
    n_h = rows.shape[0]
    base = np.empty(int(idm[_NV]))
    inter = np.zeros(int(idm[_NT]) * int(idm[_NA]))
    pred = np.empty(n_grid)
    weights = np.empty(n_grid)
    index = np.empty(n_grid, dtype=np.int64)
    for h in range(n_h):
        out = state[h]
        j = source[h]
        if j < 0:
            for g in range(n_grid):
                out[g] = idm[_LOG_UNIFORM]
            out[n_grid + SCORE] = idm[_PRIOR_SCORE]
        else:
            prior = old_state[j]
            _predict_row(prior[n_grid + PREV_SPEED], prior[n_grid + PREV_CLOSING],
                         prior[n_grid + PREV_GAP], prior[n_grid + PREV_HAS] != 0.0, idm,
                         base, inter, pred)
            observed = accel[rows[h]]
            for g in range(n_grid):
                resid = (observed - pred[g]) / noise
                resid *= resid
                resid *= 0.5
                out[g] = keep * prior[g] - resid
            top = -np.inf
            for g in range(n_grid):
                if out[g] > top or out[g] != out[g]:  # numpy's maximum keeps a NaN
                    top = out[g]
            # exp(u) below 2^-1022 (subnormal or 0, which libm computes 3-4 times slower) is
            # taken as 0: the weights hold exp(0) = 1, whose last bit is 2^-52, and a weight
            # that small changes only partial sums below 2^-969, which the sum then loses
            # (tests/risk compare the normalisers). The exp loop runs over the others only
            # (a branch inside it would be turned into a select, computing every exp).
            n_exp = 0
            for g in range(n_grid):
                u = out[g] - top
                out[g] = u
                weights[g] = 0.0
                if u >= LOG_MIN_NORMAL:
                    index[n_exp] = g
                    n_exp += 1
            for k in range(n_exp):
                weights[index[k]] = np.exp(out[index[k]])
            total = pairwise_sum(weights)  # the row is exactly n_grid long
            log_total = np.log(total)
            for g in range(n_grid):
                out[g] -= log_total
            out[n_grid + SCORE] = _dot(weights, grid_score) / total
        # what this vehicle's next reported acceleration answers
        i = rows[h]
        has = has_leader[i]
        out[n_grid + PREV_SPEED] = speed[i]
        out[n_grid + PREV_CLOSING] = closing[i] if has else 0.0
        out[n_grid + PREV_GAP] = gap[i] if has else 1.0
        out[n_grid + PREV_HAS] = 1.0 if has else 0.0


@njit(cache=True)
def tracker_update_kernel(old_state: Any, source: Any, speed: Any, accel: Any, closing: Any,
                          gap: Any, has_leader: Any, idm: Any,
                          state: Any) -> None:  # pragma: no cover - compiled
    """:func:`update_humans` of H humans given as (H,) arrays (human h is row h)."""
    update_humans(old_state, source, np.arange(speed.shape[0]), speed, accel, closing, gap,
                  has_leader, idm, state)


@njit(cache=True)
def idm_predict_kernel(speed: Any, closing: Any, gap: Any, has_leader: Any, idm: Any,
                       out: Any) -> None:  # pragma: no cover - compiled
    """(H, G) IDM acceleration of H vehicles under each of the G grid points."""
    base = np.empty(int(idm[_NV]))
    inter = np.zeros(int(idm[_NT]) * int(idm[_NA]))
    for h in range(speed.shape[0]):
        _predict_row(speed[h], closing[h], gap[h], has_leader[h], idm, base, inter, out[h])

"""Compiled kernels of the particle filter's step (``ParticleFilter.update``).

Plain loops over vehicles and particles doing the numpy implementation's operations
(``tests/risk/reference_estimator.py``) in the same order, so the results agree to the last
bit: row sums are numpy's pairwise summation, the resampling's binary search is numpy's
``searchsorted``, ``np.power``'s scalar-exponent shortcuts are kept. The random draws and the
argsort stay in numpy (the callers pass their results in): the seeded sequence is unchanged
and tied logits (common at the clip bound) keep numpy's order in the quantile's running sum.
Comparisons leave a NaN as ``np.maximum`` / ``np.minimum`` do, although every input is finite.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from rarl_safe.risk._kernels_sum import pairwise_sum

FloatArray = NDArray[np.float64]


@njit(cache=True, error_model="numpy")
def pf_predict(logit: FloatArray, noise: FloatArray, log_lr: FloatArray, keep: float,
               pull: float, walk_std: float, bound: float, lr_bound: float, z: FloatArray,
               shifted: FloatArray, lr: FloatArray) -> None:  # pragma: no cover - compiled
    """The particle filter's transition: ``z`` (the new logits, clipped to +-bound), the
    log likelihood ratios clipped to +-lr_bound into ``lr`` and ``shifted = z + lr``."""
    n, k = logit.shape
    for i in range(n):
        ratio = log_lr[i]
        if ratio < -lr_bound:
            ratio = -lr_bound
        if ratio > lr_bound:
            ratio = lr_bound
        lr[i] = ratio
        for j in range(k):
            v = logit[i, j] * keep
            v += pull
            v += noise[i, j] * walk_std
            if v < -bound:
                v = -bound
            if v > bound:
                v = bound
            z[i, j] = v
            shifted[i, j] = v + ratio


@njit(cache=True, error_model="numpy")
def pf_weigh(weight: FloatArray, z: FloatArray, shifted: FloatArray, lr: FloatArray,
             order: NDArray[np.int64], alpha: float, quantile: float, ess_threshold: float,
             w: FloatArray, out: FloatArray, ess: FloatArray,
             resampled: NDArray[np.bool_]) -> int:  # pragma: no cover - compiled
    """The particle filter's weights and summary after :func:`pf_predict`: rows of
    ``weight`` that lost every weight reset to 1/K (in place), the weights times
    ``P(x | r)^alpha`` normalised into ``w``, the summary of ``sigmoid(shifted)`` into
    ``out`` (mean, variance, upper quantile; ``order``: numpy's argsort of each row of
    ``shifted``, so that ties are summed in its order), ``ess``, and the rows below
    ``ess_threshold`` flagged in ``resampled``; returns how many are flagged."""
    n, k = z.shape
    inv_k = 1.0 / k
    risk = np.empty(k)
    work = np.empty(k)
    count = 0
    for i in range(n):
        gain = math.expm1(lr[i])
        alive = False
        for j in range(k):
            if weight[i, j] > 0.0:
                alive = True
                break
        if not alive:  # a row whose weights were all lost restarts uniform
            for j in range(k):
                weight[i, j] = inv_k
        for j in range(k):
            factor = 1.0 / (1.0 + math.exp(-z[i, j]))
            risk[j] = 1.0 / (1.0 + math.exp(-shifted[i, j]))
            factor *= gain
            work[j] = factor + 1.0
        # x ** 1 == x: skipped (a loop of its own: inside the one above, the compiler
        # evaluates pow for every particle and selects); np.power with a scalar exponent
        # of 0.5 or 2 is sqrt or the square (libm's pow can differ in the last bit)
        if alpha == 0.5:
            for j in range(k):
                work[j] = math.sqrt(work[j])
        elif alpha == 2.0:
            for j in range(k):
                work[j] = work[j] * work[j]
        elif alpha != 1.0:
            for j in range(k):
                work[j] = work[j] ** alpha
        for j in range(k):
            w[i, j] = weight[i, j] * work[j]
        total = pairwise_sum(w[i])
        for j in range(k):
            w[i, j] /= total
            work[j] = w[i, j] * risk[j]
        mean = pairwise_sum(work)
        for j in range(k):
            work[j] *= risk[j]
        var = pairwise_sum(work) - mean * mean
        if var < 0.0:
            var = 0.0
        out[0, i] = mean
        out[1, i] = var
        # weighted quantile: the count of sorted slots whose cumulative weight is below the
        # level (the first slot that reaches it: the cumulative weight increases)
        cumulative = w[i, order[i, 0]]
        slot = 1 if cumulative < quantile else 0
        for j in range(1, k):
            cumulative += w[i, order[i, j]]
            if cumulative < quantile:
                slot += 1
        if slot > k - 1:
            slot = k - 1
        out[2, i] = risk[order[i, slot]]
        for j in range(k):
            work[j] = w[i, j] * w[i, j]
        e = 1.0 / pairwise_sum(work)
        ess[i] = e
        flag = e < ess_threshold
        resampled[i] = flag
        if flag:
            count += 1
    return count


@njit(cache=True, error_model="numpy")
def _non_decreasing(a: FloatArray) -> bool:  # pragma: no cover - compiled
    """Whether ``a`` never decreases (a loop: numba compiles no generator for ``all``)."""
    for m in range(1, a.shape[0]):  # noqa: SIM110
        if a[m] < a[m - 1]:
            return False
    return True


@njit(cache=True, error_model="numpy")
def _numpy_binsearch_right(arr: FloatArray, keys: FloatArray,
                           found: NDArray[np.int64]) -> None:  # pragma: no cover - compiled
    """numpy's ``searchsorted(arr, keys, side="right")`` step by step (npy_binsearch: the
    window kept from the previous key), so that an unsorted ``arr`` gives its answers too."""
    size = arr.shape[0]
    low = 0
    high = size
    last_key = keys[0] if keys.shape[0] else 0.0
    for m in range(keys.shape[0]):
        key = keys[m]
        if last_key < key:
            high = size
        else:
            low = 0
            high = high + 1 if high < size else size
        last_key = key
        while low < high:
            mid = low + ((high - low) >> 1)
            if arr[mid] <= key:
                low = mid + 1
            else:
                high = mid
        found[m] = low


@njit(cache=True, error_model="numpy")
def systematic_indices(weight: FloatArray,
                       uniform: FloatArray) -> NDArray[np.int64]:  # pragma: no cover
    """(R, K) indices each row keeps by systematic resampling with one uniform per row, as
    the numpy version: the rows' cumulative weights and points shifted by the row number
    (when R > 1) and searched as one flat array with ``searchsorted(side="right")``."""
    rows, k = weight.shape
    flat_cum = np.empty(rows * k)
    shift = rows > 1
    for r in range(rows):
        base = r * k
        acc = weight[r, 0]
        flat_cum[base] = acc
        for j in range(1, k):
            acc += weight[r, j]
            flat_cum[base + j] = acc
        flat_cum[base + k - 1] = 1.0  # rounding must not leave the last slot unreachable
        if shift:
            for j in range(k):
                flat_cum[base + j] += float(r)
    size = rows * k
    keys = np.empty(size)
    for r in range(rows):
        for j in range(k):
            key = uniform[r] + float(j)
            key /= k
            if shift:
                key += float(r)
            keys[r * k + j] = key
    found = np.empty(size, dtype=np.int64)
    if _non_decreasing(flat_cum) and _non_decreasing(keys):
        # sorted array, sorted keys: every binary search gives the count of entries <= key,
        # found by one merge walk
        p = 0
        for m in range(size):
            while p < size and flat_cum[p] <= keys[m]:
                p += 1
            found[m] = p
    else:  # a running sum overshot 1 (rounding): numpy's exact steps on an unsorted array
        _numpy_binsearch_right(flat_cum, keys, found)
    local = np.empty((rows, k), dtype=np.int64)
    for r in range(rows):
        for j in range(k):
            idx = found[r * k + j] - r * k if shift else found[r * k + j]
            if idx < 0:
                idx = 0
            if idx > k - 1:
                idx = k - 1
            local[r, j] = idx
    return local


@njit(cache=True, error_model="numpy")
def pf_resample(z: FloatArray, w: FloatArray, rows: NDArray[np.int64],
                uniform: FloatArray) -> None:  # pragma: no cover - compiled
    """Systematic resampling of the vehicles ``rows`` of the logits ``z`` and weights ``w``
    (in place: their weights become 1/K)."""
    r_count = rows.shape[0]
    k = z.shape[1]
    sub = np.empty((r_count, k))
    for a in range(r_count):
        for j in range(k):
            sub[a, j] = w[rows[a], j]
    keep = systematic_indices(sub, uniform)
    inv_k = 1.0 / k
    row = np.empty(k)
    for a in range(r_count):
        i = rows[a]
        for j in range(k):
            row[j] = z[i, j]
        for j in range(k):
            z[i, j] = row[keep[a, j]]
            w[i, j] = inv_k

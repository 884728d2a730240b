"""Compiled kernels of the particle filter's step (``ParticleFilter.update``, and inside the
estimator's one call per step, ``kernels.estimator.estimator_step``).

Plain loops over vehicles and particles; the results agree with the numpy implementation
(``tests/risk/reference_estimator.py``) to rounding (the tests hold them to 1e-12), not to the
last bit: libm's ``exp``, ``sigmoid(z + log lambda)`` from ``exp(-z)`` times ``exp(-log lambda)``
(one ``exp`` per particle instead of two), and the order of the weighted quantile's running
sum, which follows the filter's own sort (ties, common at the clip bound, in another order than
numpy's argsort). Row sums are numpy's pairwise summation, ``np.power``'s scalar-exponent
shortcuts are kept, and the resampling is numpy's ``searchsorted`` step by step, so that the
same weights give the same particles. The random draws are made before the call
and passed in (``kernels.normal``; a ``np.random.Generator`` costs ~20 us to unbox per call).
Comparisons leave a NaN as ``np.maximum`` / ``np.minimum`` do, although every input is finite.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.typing import NDArray

from rarl_safe.risk.kernels.sum import pairwise_sum

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# the particle filter's per-config constants, packed once (``ParticleFilter``)
P_KEEP, P_PULL, P_WALK_STD, P_BOUND, P_LR_BOUND = 0, 1, 2, 3, 4
P_ALPHA, P_QUANTILE, P_ESS_THRESHOLD, P_ESS_UNIFORM = 5, 6, 7, 8
P_SIZE = 9
_EXP_SAFE = 700.0  # |x| below this: exp(x) and 2^round(x / ln 2) are normal numbers
_SHIFT = 6755399441055744.0  # 1.5 * 2^52: adding it rounds a float below 2^51 to an integer
_SHIFT_BITS = 0x4338000000000000  # its bit pattern (that integer sits in the low bits)
_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01  # ln 2 in two parts (fdlibm's): n * _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10


@njit(cache=True, error_model="numpy")
def exp_neg_into(x: FloatArray, out: FloatArray,
                 scale: FloatArray) -> None:  # pragma: no cover - compiled
    """``out = exp(-x)`` for ``|x| <= 700``, within 2 ulp of libm's: ``2^n e^r`` with
    ``n = round(-x / ln 2)``, ``|r| <= ln 2 / 2`` and e^r by its Taylor polynomial to degree
    13 (truncation below 1e-17) by Estrin's scheme, in loops without calls, so that the
    compiler vectorises them (libm's ``exp`` is a call per element, ~2x slower here).
    ``scale``: scratch of ``out``'s length (``2^n``, built in its bits)."""
    bits = scale.view(np.int64)
    for j in range(x.shape[0]):
        v = -x[j]
        t = v * _LOG2E + _SHIFT
        scale[j] = t
        n = t - _SHIFT
        r = v - n * _LN2_HI
        r -= n * _LN2_LO
        # Estrin's scheme: four levels of dependent products instead of Horner's thirteen
        r2 = r * r
        r4 = r2 * r2
        low = (1.0 + r) + (0.5 + r * (1.0 / 6.0)) * r2
        low += ((1.0 / 24.0 + r * (1.0 / 120.0))
                + (1.0 / 720.0 + r * (1.0 / 5040.0)) * r2) * r4
        high = ((1.0 / 40320.0 + r * (1.0 / 362880.0))
                + (1.0 / 3628800.0 + r * (1.0 / 39916800.0)) * r2)
        high += (1.0 / 479001600.0 + r * (1.0 / 6227020800.0)) * r4
        out[j] = low + high * (r4 * r4)
    for j in range(x.shape[0]):
        bits[j] = (bits[j] - _SHIFT_BITS + 1023) << 52
    for j in range(x.shape[0]):
        out[j] *= scale[j]


@njit(cache=True, error_model="numpy")
def weighted_upper(risk: FloatArray, w: FloatArray, level: float, guess: float,
                   key: FloatArray, key_weight: FloatArray) -> float:  # pragma: no cover
    """The weighted upper quantile of ``risk``: the value at the first slot, in increasing
    order, whose running weight reaches ``level`` (the last when none does), without a sort.
    From the whole weight down, the largest particle is taken off while the weight below it
    still reaches the level: a few passes (one per particle of the top ``1 - level`` of the
    weight), over the particles above ``guess`` only (the mean: that tail usually holds
    several times ``1 - level`` of the weight), over all of them when that tail runs out.
    ``w`` must be normalised (the whole weight is taken as 1). ``key``, ``key_weight``:
    scratch of the row's length. The running weight is summed in another order than the numpy
    version's (argsort, cumsum): the same to rounding; tied particles have the same value,
    whichever is taken."""
    k = risk.shape[0]
    total = 1.0  # the weights are normalised: their sum is 1 to rounding
    m = 0
    for j in range(k):  # no branch: the particles above the guess, compacted
        key[m] = risk[j]
        key_weight[m] = w[j]
        m += 1 if risk[j] > guess else 0
    for attempt in range(2):
        if attempt == 1:  # the quantile is not above the guess: every particle
            total = 1.0
            m = k
            for j in range(k):
                key[j] = risk[j]
                key_weight[j] = w[j]
        while m > 0:
            best = 0
            top = key[0]
            for a in range(1, m):
                v = key[a]
                if v > top:
                    top = v
                    best = a
            rest = total - key_weight[best]  # the running weight just below the largest
            if rest < level or (attempt == 1 and m == 1):
                return top
            total = rest
            m -= 1
            key[best] = key[m]
            key_weight[best] = key_weight[m]
    return risk[0]  # not reached: the last pass over every particle returns


@njit(cache=True, error_model="numpy")
def pf_step(c: FloatArray, log_lr: FloatArray, logit: FloatArray, weight: FloatArray,
            noise: FloatArray, out: FloatArray, ess: FloatArray,
            resampled: NDArray[np.bool_]) -> int:  # pragma: no cover - compiled
    """One particle filter step before resampling, in place: the transition of ``logit``
    (``keep z + pull + walk_std noise``, clipped), the weights times ``P(x | r)^alpha`` with
    the clipped ``log_lr`` (rows that lost every weight restart at 1/K; with alpha = 0 and
    uniform weights everywhere they stay 1/K), the summary of ``sigmoid(logit + log lambda)``
    into ``out`` (mean, variance, upper quantile), ``ess`` and the rows below the threshold
    flagged in ``resampled``; returns how many are flagged. ``c``: the ``P_*`` constants."""
    n, k = logit.shape
    keep, pull, walk_std, bound = c[P_KEEP], c[P_PULL], c[P_WALK_STD], c[P_BOUND]
    lr_bound, alpha, quantile = c[P_LR_BOUND], c[P_ALPHA], c[P_QUANTILE]
    threshold, ess_uniform = c[P_ESS_THRESHOLD], c[P_ESS_UNIFORM]
    fast_exp = bound <= _EXP_SAFE and lr_bound <= _EXP_SAFE
    one_division = fast_exp and 2.0 * bound + lr_bound <= _EXP_SAFE
    inv_k = 1.0 / k
    lr = np.empty(n)
    finite = True
    for i in range(n):
        ratio = log_lr[i]
        if ratio < -lr_bound:
            ratio = -lr_bound
        if ratio > lr_bound:
            ratio = lr_bound
        lr[i] = ratio
        if not math.isfinite(ratio):
            finite = False
    # alpha = 0 with uniform weights everywhere: the weights stay exactly 1/K
    uniform = alpha == 0.0 and finite
    if uniform:
        for i in range(n):
            for j in range(k):
                if weight[i, j] != inv_k:
                    uniform = False
    risk = np.empty(k)
    work = np.empty(k)
    second = np.empty(k)
    square = np.empty(k)
    scratch = np.empty(k)  # the exp's powers of two, then the quantile's candidates
    key_weight = np.empty(k)  # the quantile's candidates' weights
    count = 0
    for i in range(n):
        ratio = lr[i]
        gain = math.expm1(ratio)
        down = math.exp(-ratio)
        z = logit[i]
        for j in range(k):
            v = z[j] * keep
            v += pull
            v += noise[i, j] * walk_std
            if v < -bound:
                v = -bound
            if v > bound:
                v = bound
            z[j] = v
        w = weight[i]
        if not uniform:
            alive = False
            for j in range(k):
                if w[j] > 0.0:
                    alive = True
                    break
            if not alive:  # a row whose weights were all lost restarts uniform
                for j in range(k):
                    w[j] = inv_k
        if fast_exp:
            exp_neg_into(z, risk, scratch)
        else:  # bounds beyond ~700, where exp(-z) exp(-lr) could be 0 * inf: libm's exp
            for j in range(k):
                risk[j] = math.exp(-z[j])
                work[j] = math.exp(-(z[j] + ratio))
        if one_division and not uniform and alpha == 1.0:  # the default, in one loop
            for j in range(k):
                # sigmoid(z) and sigmoid(z + lr) = 1 / (1 + exp(-z) exp(-lr)): no second exp
                # per particle, one division for both (the product of the denominators is
                # below e^(2 bound + lr bound): checked per call, cannot overflow)
                t = 1.0 + risk[j]
                x = 1.0 + risk[j] * down
                inv = 1.0 / (t * x)
                factor = x * inv
                risk[j] = t * inv
                factor *= gain
                w[j] *= factor + 1.0
        else:
            if fast_exp:
                for j in range(k):
                    work[j] = risk[j] * down
            for j in range(k):
                factor = 1.0 / (1.0 + risk[j])
                risk[j] = 1.0 / (1.0 + work[j])
                factor *= gain
                work[j] = factor + 1.0
            if not uniform:
                # np.power with a scalar exponent of 0.5 or 2 is sqrt or the square; x ** 1
                # = x (loops of their own: in one loop, pow would be evaluated and selected)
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
                    w[j] *= work[j]
        if not uniform:
            scale = 1.0 / pairwise_sum(w)  # normalised by one division per row
            for j in range(k):
                w[j] *= scale
        for j in range(k):  # the summands of the mean, the second moment and 1 / ESS
            weighted = w[j] * risk[j]
            work[j] = weighted
            second[j] = weighted * risk[j]
            square[j] = w[j] * w[j]
        mean = pairwise_sum(work)
        var = pairwise_sum(second) - mean * mean
        if var < 0.0:
            var = 0.0
        out[0, i] = mean
        out[1, i] = var
        out[2, i] = weighted_upper(risk, w, quantile, mean, scratch, key_weight)
        e = ess_uniform if uniform else 1.0 / pairwise_sum(square)
        ess[i] = e
        flag = e < threshold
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
def pf_resample(logit: FloatArray, weight: FloatArray, resampled: NDArray[np.bool_],
                uniform: FloatArray) -> None:  # pragma: no cover - compiled
    """Systematic resampling of the rows flagged in ``resampled`` (one uniform each, in row
    order) of the logits and weights, in place: their weights become 1/K."""
    n, k = logit.shape
    r_count = uniform.shape[0]
    rows = np.empty(r_count, dtype=np.int64)
    a = 0
    for i in range(n):
        if resampled[i] and a < r_count:
            rows[a] = i
            a += 1
    sub = np.empty((r_count, k))
    for a in range(r_count):
        for j in range(k):
            sub[a, j] = weight[rows[a], j]
    keep = systematic_indices(sub, uniform)
    inv_k = 1.0 / k
    row = np.empty(k)
    for a in range(r_count):
        i = rows[a]
        for j in range(k):
            row[j] = logit[i, j]
        for j in range(k):
            logit[i, j] = row[keep[a, j]]
            weight[i, j] = inv_k

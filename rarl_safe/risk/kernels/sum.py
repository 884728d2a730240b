"""numpy's pairwise summation, compiled: what ``np.add.reduce`` gives for a contiguous row,
bit for bit, for the risk kernels (``kernels.features``, ``kernels.particle``,
``kernels.estimator``)."""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_PW_BLOCK = 128  # numpy's PW_BLOCKSIZE


@njit(cache=True, error_model="numpy")
def _block_sum(a: FloatArray, start: int, n: int) -> float:  # pragma: no cover - compiled
    """numpy's pairwise summation of ``a[start:start + n]`` for ``n <= 128``: a plain loop
    below 8, else 8 accumulators combined as a tree, then the remainder."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[start + i]
        return res
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    end = n - n % 8
    i = 8
    while i < end:
        j = start + i
        r0 += a[j]
        r1 += a[j + 1]
        r2 += a[j + 2]
        r3 += a[j + 3]
        r4 += a[j + 4]
        r5 += a[j + 5]
        r6 += a[j + 6]
        r7 += a[j + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[start + i]
        i += 1
    return res


@njit(cache=True, error_model="numpy")
def _split(n: int) -> int:  # pragma: no cover - compiled
    """Where numpy splits a pairwise sum of ``n > 128`` terms: half, rounded down to 8."""
    half = n // 2
    return half - half % 8


@njit(cache=True, error_model="numpy")
def _stack_sum(a: FloatArray, start: int, n: int) -> float:  # pragma: no cover - compiled
    """numpy's recursive pairwise summation with an explicit stack (numba's on-disk cache
    cannot hold recursive functions): each frame sums its left half, then its right half."""
    starts = np.empty(64, dtype=np.int64)
    sizes = np.empty(64, dtype=np.int64)
    phase = np.zeros(64, dtype=np.int64)
    left = np.empty(64)
    top = 0
    starts[0], sizes[0], phase[0] = start, n, 0
    ret = 0.0
    while top >= 0:
        s, m = starts[top], sizes[top]
        if m <= _PW_BLOCK:
            ret = _block_sum(a, s, m)
            top -= 1
            continue
        half = _split(m)
        if phase[top] == 0:
            phase[top] = 1
            top += 1
            starts[top], sizes[top], phase[top] = s, half, 0
        elif phase[top] == 1:
            left[top] = ret
            phase[top] = 2
            top += 1
            starts[top], sizes[top], phase[top] = s + half, m - half, 0
        else:
            ret = left[top] + ret
            top -= 1
    return ret


@njit(cache=True, error_model="numpy")
def _sum1(a: FloatArray, start: int, n: int) -> float:  # pragma: no cover - compiled
    """Pairwise sum of up to ~256 terms without allocating (one split, then blocks)."""
    if n <= _PW_BLOCK:
        return _block_sum(a, start, n)
    half = _split(n)
    if n - half > _PW_BLOCK:
        return _stack_sum(a, start, n)
    return _block_sum(a, start, half) + _block_sum(a, start + half, n - half)


@njit(cache=True, error_model="numpy")
def _pairwise(a: FloatArray, start: int, n: int) -> float:  # pragma: no cover - compiled
    """numpy's pairwise summation of ``a[start:start + n]`` (blocks of 128 split in halves);
    the sizes of a particle row (up to ~512) never allocate."""
    if n <= _PW_BLOCK:
        return _block_sum(a, start, n)
    half = _split(n)
    if n - half > 2 * _PW_BLOCK:
        return _stack_sum(a, start, n)
    return _sum1(a, start, half) + _sum1(a, start + half, n - half)


@njit(cache=True, error_model="numpy")
def pairwise_sum(a: FloatArray) -> float:  # pragma: no cover - compiled
    """``np.add.reduce`` of a contiguous 1-d array, bit for bit (identity 0 plus the sum)."""
    return 0.0 + _pairwise(a, 0, a.shape[0])

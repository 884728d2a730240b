"""What the feature reference's BLAS products compute, as compiled helpers of the feature
kernels (``_kernels_features``): a fused multiply-add and OpenBLAS's ``dgemv_t`` order.

The numpy reference (``tests/risk/reference_features.py``, and the direct formulation that
``tests/risk/test_fast_path.py`` compares the dense neighbourhood with, bit for bit) computes
the occlusion test's dot products and the neighbour speed moments as BLAS matrix products.
The kernels follow the order of the OpenBLAS build numpy ships here (its Haswell kernels,
which this machine's AMD CPU runs), so they give the same bits; under another BLAS they would
differ in the last bits only.
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir  # type: ignore[import-untyped]
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["fma", "gemv_sums"]


def _fma_typer(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
    """``a * b + c`` with one rounding (LLVM's ``llvm.fma.f64``; the FMA instruction where the
    CPU has one, a correctly rounded library call elsewhere)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]),
                                            "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


fma: Any = intrinsic(_fma_typer)  # called inside kernels as fma(a, b, c)


@njit(cache=True)
def gemv_sums(mask: Any, x: Any, y: Any, row: int,
              n_rows: int) -> tuple[float, float]:  # pragma: no cover - compiled
    """``sum_k mask[k] x[k]`` and ``sum_k mask[k] y[k]`` for a 0/1 ``mask``, in the order in
    which OpenBLAS's ``dgemv_t`` (Haswell kernels) sums output ``row`` of numpy's ``A @ x``
    for a C-ordered (n_rows, m) 0/1 matrix ``A`` (``mask`` its row; the products are exact, so
    its fused and plain multiply-adds agree, and adding ``x[k]`` or +0 is the same): four
    lanes over the first ``m - m % 4`` terms, combined ``(l0 + l2) + (l1 + l3)``, except in
    the rows of its 2-row kernel (the pair after the last full group of 4 rows), which has two
    lanes; then the remaining terms in order, added at the end. (A single row, which numpy
    sums with ``ddot``, would differ; so would a general ``A``.)"""
    m = mask.shape[0]
    m1 = m - m % 4
    first = n_rows - n_rows % 4
    if first <= row < first + (n_rows & 2):
        a0 = 0.0
        a1 = 0.0
        b0 = 0.0
        b1 = 0.0
        for k in range(0, m1, 2):
            if mask[k]:
                a0 += x[k]
                b0 += y[k]
            if mask[k + 1]:
                a1 += x[k + 1]
                b1 += y[k + 1]
        sum_x = a0 + a1
        sum_y = b0 + b1
    else:
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        b0 = 0.0
        b1 = 0.0
        b2 = 0.0
        b3 = 0.0
        for k in range(0, m1, 4):
            if mask[k]:
                a0 += x[k]
                b0 += y[k]
            if mask[k + 1]:
                a1 += x[k + 1]
                b1 += y[k + 1]
            if mask[k + 2]:
                a2 += x[k + 2]
                b2 += y[k + 2]
            if mask[k + 3]:
                a3 += x[k + 3]
                b3 += y[k + 3]
        sum_x = (a0 + a2) + (a1 + a3)
        sum_y = (b0 + b2) + (b1 + b3)
    if m1 < m:
        tail_x = x[m1] if mask[m1] else 0.0
        tail_y = y[m1] if mask[m1] else 0.0
        for k in range(m1 + 1, m):
            if mask[k]:
                tail_x += x[k]
                tail_y += y[k]
        sum_x += tail_x
        sum_y += tail_y
    return sum_x, sum_y

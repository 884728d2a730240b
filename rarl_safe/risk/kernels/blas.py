"""A fused multiply-add for the feature kernels (``kernels.features``).

The numpy reference (``tests/risk/reference_features.py``, and the direct formulation that
``tests/risk/test_fast_path.py`` compares the dense neighbourhood with) computes the occlusion
test's 2-d dot products as BLAS matrix products, which round them with one fused
multiply-add; the kernel does the same, so that the occlusion decisions agree with the
reference also at exact ties. (The neighbour speed moments are plain running sums: they agree
with the reference's BLAS products to rounding, not in the last bit.)
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir  # type: ignore[import-untyped]
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["fma"]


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

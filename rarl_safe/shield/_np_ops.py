"""numpy's element-wise ``maximum`` and ``minimum`` for the shield's compiled kernels.

numpy returns NaN if either operand is NaN and, on ties, its *second* operand (which decides
the sign of a zero result: ``maximum(-0.0, 0.0)`` is ``0.0``, ``maximum(0.0, -0.0)`` is
``-0.0``, for every array length). The kernels use these so that their results equal the
numpy versions' bit for bit, zeros' signs included.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def np_max(a: float, b: float) -> float:  # pragma: no cover - compiled
    """``numpy.maximum(a, b)``."""
    if a != a:
        return a
    return a if a > b else b


@njit(cache=True, inline="always")
def np_min(a: float, b: float) -> float:  # pragma: no cover - compiled
    """``numpy.minimum(a, b)``."""
    if a != a:
        return a
    return a if a < b else b

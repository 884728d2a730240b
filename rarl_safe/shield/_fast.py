"""Small numpy idioms that cost less per call than their obvious spelling.

The shield runs at control rate on small arrays, where numpy's per-call overhead
dominates; these are measured to be 2 to 8 times cheaper than ``np.append``,
``ndarray.any`` and ``np.flatnonzero`` on arrays of a few dozen entries.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def with_zero(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """``values`` with a 0.0 appended, so that index -1 reads 0 (obstacle, no leader)."""
    out = np.empty(values.shape[0] + 1)
    out[:-1] = values
    out[-1] = 0.0
    return out


def with_false(values: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``values`` with False appended, so that index -1 reads False."""
    out = np.empty(values.shape[0] + 1, dtype=bool)
    out[:-1] = values
    out[-1] = False
    return out


def any_true(mask: NDArray[np.bool_]) -> bool:
    """``mask.any()``."""
    return bool(np.count_nonzero(mask))


def indices(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """``np.flatnonzero(mask)`` for a 1-D mask."""
    return mask.nonzero()[0]


def clip(
    values: NDArray[np.float64], low: NDArray[np.float64], high: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``np.clip`` for ``low <= high``."""
    return np.minimum(np.maximum(values, low), high)

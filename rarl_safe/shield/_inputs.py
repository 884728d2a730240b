"""Validation of the per-vehicle inputs of ``Shield.filter`` (clear errors naming the index)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rarl_safe.shield.scene import Scene

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def lane_vector(values: ArrayLike, n: int, ctrl: BoolArray, scene: Scene) -> NDArray[np.int64]:
    arr = np.asarray(values)
    if arr.shape != (n,):
        raise ValueError(f"lane_change must have shape ({n},) like the scene, got {arr.shape}")
    # numbers: three comparisons are np.isin's answer at a fraction of its cost
    valid = ((arr == -1) | (arr == 0) | (arr == 1)) if arr.dtype.kind in "iufb" else np.isin(
        arr, (-1, 0, 1))
    bad = ctrl & ~valid
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"lane_change[{i}] = {arr[i]!r} (vehicle {scene.name(i)}) must be -1, 0 or +1"
        )
    return np.where(ctrl, arr, 0).astype(np.int64)


def vector(values: ArrayLike, n: int, name: str, check: BoolArray, scene: Scene) -> FloatArray:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) like the scene, got {arr.shape}")
    if np.count_nonzero(np.isfinite(arr)) != n:
        bad = check & ~np.isfinite(arr)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"{name}[{i}] = {float(arr[i])} (controlled vehicle {scene.name(i)}) must be finite"
            )
    return arr

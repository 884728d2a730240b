"""One compiled pass over the arrays of a shield scene: are they what the validating
constructors (``Scene``, ``LateralRelations``, ``ConflictRelations``) would accept?

The SUMO adapter builds a scene every control step from the bridge's arrays. Checking them
field by field in numpy costs dozens of small calls (tens of microseconds) per step; this
kernel checks every value in one call and the adapter then fills the dataclasses directly.
When it answers ``False`` the adapter calls the validating constructors instead, which raise
the usual error naming the field and index; so the fast path accepts exactly what the
validated path accepts (tests/shield/test_trusted_scene.py).

Shapes and dtypes are checked by the caller before the call (the kernel is compiled for
float64 / int64 / bool arrays of the shapes given in its docstring).
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit


@njit(cache=True)
def scene_arrays_ok(speed: Any, pairs: Any, gap: Any, lat_pairs: Any, lat_side: Any,
                    lat_role: Any, lat_gap: Any, obstacle: Any, conf_pairs: Any, entry: Any,
                    exit_: Any, priority: Any) -> bool:  # pragma: no cover - compiled
    """``speed`` (N,) finite >= 0; ``pairs`` (M, 2) follower in [0, N), leader in [-1, N),
    not itself; ``gap`` (M,) finite >= 0; ``lat_pairs`` (K, 2) in [0, N), not itself;
    ``lat_side`` / ``lat_role`` (K,) +-1; ``lat_gap`` (K,) finite >= 0; ``obstacle`` (N, 2)
    >= 0 (inf allowed, NaN not); ``conf_pairs`` (C, 2) < N; ``entry`` / ``exit_`` (C, 2)
    finite, exit >= entry; ``priority`` (C,) in {-1, 0, 1}. NaN fails every comparison."""
    n = speed.shape[0]
    for i in range(n):
        v = speed[i]
        if not (math.isfinite(v) and v >= 0.0):
            return False
    for k in range(pairs.shape[0]):
        f, lead = pairs[k, 0], pairs[k, 1]
        if f < 0 or f >= n or lead < -1 or lead >= n or f == lead:
            return False
        g = gap[k]
        if not (math.isfinite(g) and g >= 0.0):
            return False
    for k in range(lat_pairs.shape[0]):
        a, b = lat_pairs[k, 0], lat_pairs[k, 1]
        if a < 0 or a >= n or b < 0 or b >= n or a == b:
            return False
        if (lat_side[k] != 1 and lat_side[k] != -1) or (lat_role[k] != 1 and lat_role[k] != -1):
            return False
        g = lat_gap[k]
        if not (math.isfinite(g) and g >= 0.0):
            return False
    for i in range(obstacle.shape[0]):
        for c in range(2):
            if not obstacle[i, c] >= 0.0:
                return False
    for k in range(conf_pairs.shape[0]):
        if conf_pairs[k, 0] >= n or conf_pairs[k, 1] >= n:
            return False
        p = priority[k]
        if p != -1 and p != 0 and p != 1:
            return False
        for c in range(2):
            lo, hi = entry[k, c], exit_[k, c]
            if not (math.isfinite(lo) and math.isfinite(hi) and hi >= lo):
                return False
    return True

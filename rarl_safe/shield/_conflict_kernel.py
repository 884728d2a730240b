"""Compiled (numba) pairwise rule of :func:`rarl_safe.shield.conflict.yield_obstacles`.

The numpy version spent ~40 small calls per step on (C, 2) arrays; this kernel runs the same
rule relation by relation with the same floating-point operations per element (``v**2`` is
numpy's square, ``v * v``; square root and division are IEEE's in both), so which vehicle goes
is decided identically (``tests/shield/reference_conflicts.py`` keeps the numpy version,
``tests/shield/test_conflict_kernel.py`` compares them). The cycle release
(``conflict.release_cycles``) stays in numpy: it runs only where waits close a cycle.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from rarl_safe.shield._np_ops import np_max


@njit(cache=True, inline="always")
def _cover(dist_m: float, speed: float, accel: float) -> float:  # pragma: no cover - compiled
    """``conflict._time_to_cover`` of one element."""
    dist = np_max(dist_m, 0.0)
    if accel <= 0.0:
        if dist == 0.0:
            return 0.0
        return dist / np_max(speed, 1e-9)
    return (math.sqrt(speed * speed + 2.0 * accel * dist) - speed) / accel


@njit(cache=True)
def pairwise_stops(pairs: Any, entry: Any, exit_: Any, priority: Any, speed: Any,
                   controlled: Any, margin: Any, two_brake: float, step_excess_m: float,
                   other_accel: float) -> Any:  # pragma: no cover - compiled
    """((C, 2) controlled sides that must stop by the pairwise rule, (C, 2) committed)."""
    c = pairs.shape[0]
    stops = np.zeros((c, 2), dtype=np.bool_)
    committed = np.zeros((c, 2), dtype=np.bool_)
    for k in range(c):
        reach = np.empty(2)
        clear = np.empty(2)
        for s in range(2):
            v = speed[pairs[k, s]]
            e = entry[k, s]
            committed[k, s] = (e <= 0.0) or (e < v * v / two_brake + step_excess_m)
            reach[s] = _cover(e, v, other_accel)
            clear[s] = _cover(exit_[k, s], v, 0.0)
        prio = priority[k]
        if prio == -1:  # first come, first served (ties: the lower index)
            first_a = reach[0] < reach[1] or (reach[0] == reach[1] and pairs[k, 0] < pairs[k, 1])
            prio = 0 if first_a else 1
        cf0 = clear[0] + margin[k, 0] <= reach[1]
        cf1 = clear[1] + margin[k, 1] <= reach[0]
        c0, c1 = committed[k, 0], committed[k, 1]
        g0 = c0 or cf0 or (prio == 0 and not c1)
        g1 = c1 or cf1 or (prio == 1 and not c0)
        clash = g0 and g1 and not cf0 and not cf1
        if clash and prio != 0 and not c0:
            g0 = False
        if clash and prio != 1 and not c1:
            g1 = False
        clash = clash and g0 and g1
        if clash and not c0:
            g0 = False
        if clash and not c1:
            g1 = False
        stops[k, 0] = controlled[pairs[k, 0]] and not g0
        stops[k, 1] = controlled[pairs[k, 1]] and not g1
    return stops, committed

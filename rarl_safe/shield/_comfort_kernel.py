"""Compiled (numba) body of :func:`rarl_safe.shield.comfort.comfort_bounds`.

One pass over the scene's relations with the numpy version's floating-point operations in
its order, per element (``maximum`` / ``minimum`` as numpy resolves NaN and ties:
``shield._np_ops``), so the bounds are the same bit for bit
(``tests/shield/reference_comfort.py`` keeps the numpy version,
``tests/shield/test_comfort_kernel.py`` compares them). The risk schedule (``b_c``, ``d0``,
``tau``, ``gamma`` per vehicle) is evaluated by the caller with numpy.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from rarl_safe.shield._np_ops import np_max, np_min


@njit(cache=True, inline="always")
def _barrier(gap: float, v: float, u: float, d0: float, tau: float,
             b: float) -> float:  # pragma: no cover - compiled
    """``comfort.comfort_barrier_m`` of one relation (both braking at ``b``)."""
    braking = v * v / (2.0 * b) - u * u / (2.0 * b)
    return gap - (d0 + tau * v + np_max(braking, 0.0))


@njit(cache=True)
def comfort_kernel(pairs: Any, gap: Any, speed: Any, controlled: Any, comfort: Any,
                   a_lo: Any, a_hi: Any, brake_all: Any, d0_all: Any, tau_all: Any,
                   decay_all: Any, dt: float) -> Any:  # pragma: no cover - compiled
    """(pair, vehicle, bound, barrier) of every comfort relation (uncontrolled follower,
    controlled leader), in relation order."""
    m = pairs.shape[0]
    count = 0
    for k in range(m):
        e = pairs[k, 1]
        if comfort[k] and e >= 0 and not controlled[pairs[k, 0]] and controlled[e]:
            count += 1
    pair = np.empty(count, dtype=np.int64)
    vehicle = np.empty(count, dtype=np.int64)
    bound = np.empty(count)
    barrier = np.empty(count)
    half_dt2 = 0.5 * dt * dt
    j = 0
    for k in range(m):
        f, e = pairs[k, 0], pairs[k, 1]
        if not (comfort[k] and e >= 0 and not controlled[f] and controlled[e]):
            continue
        b, d0, tau = brake_all[e], d0_all[e], tau_all[e]
        v, u, g = speed[f], speed[e], gap[k]
        h = _barrier(g, v, u, d0, tau, b)
        lo_e, hi_e = a_lo[e], a_hi[e]
        target = (1.0 - decay_all[e]) * h
        a_f = np_max(-b, -v / dt)  # the follower's comfortable response over the step
        v_next = np_max(v + a_f * dt, 0.0)
        if h < 0.0:  # recovery: no worse than the ego braking at comfort achieves
            a = np_min(np_max(-b, lo_e), hi_e)
            u_next = np_max(u + a * dt, 0.0)
            travel_e = u * dt + 0.5 * a * dt * dt
            travel_f = v * dt + 0.5 * a_f * dt * dt
            at_rec = _barrier(g + travel_e - travel_f, v_next, u_next, d0, tau, b)
            target = np_min(0.0, at_rec)
        b0 = g + u * dt - (v * dt + a_f * half_dt2) - d0 - tau * v_next
        bound_b = (target - b0) / half_dt2
        q = b0 - 0.5 * u * dt - v_next * v_next / (2.0 * b) - target
        disc = 0.25 * dt * dt - 2.0 * q / b
        root = b * (-0.5 * dt + math.sqrt(np_max(disc, 0.0)))
        bound_a = (root - u) / dt if disc >= 0.0 else -np.inf
        pair[j] = k
        vehicle[j] = e
        bound[j] = np_min(np_max(np_max(bound_a, bound_b), lo_e), hi_e)
        barrier[j] = h
        j += 1
    return pair, vehicle, bound, barrier

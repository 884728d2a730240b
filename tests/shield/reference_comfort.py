"""The numpy implementation of ``comfort.comfort_bounds`` before its compiled kernel
(``rarl_safe/shield/_comfort_kernel.py``), kept as the reference the kernel must equal bit
for bit (tests/shield/test_comfort_kernel.py)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield._fast import indices
from rarl_safe.shield.comfort import ComfortBounds, comfort_barrier_m, comfort_next_barrier_m
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.scene import Scene

FloatArray = NDArray[np.float64]


def comfort_bounds_numpy(
    scene: Scene, risk: FloatArray, a_lo: FloatArray, a_hi: FloatArray, cfg: ShieldConfig
) -> ComfortBounds | None:
    """The exact lower bounds of the scene's comfort relations, or None if it has none.

    Only relations with an uncontrolled follower and a controlled leader count (a controlled
    follower keeps its own barrier rows, jointly with the ego)."""
    pairs = scene.pairs
    f, e = pairs[:, 0], pairs[:, 1]
    ctrl = scene.controlled
    keep = scene.comfort & (e >= 0)
    keep[keep] &= ~ctrl[f[keep]] & ctrl[e[keep]]
    k = indices(keep)
    if k.size == 0:
        return None
    f, e = f[k], e[k]
    dt, half_dt2 = cfg.dt_s, 0.5 * cfg.dt_s * cfg.dt_s
    sched = cfg.risk
    r = risk[e]
    b = sched.comfort_brake(r)
    d0, tau = sched.standstill_gap(r), sched.response_time(r)
    v, u, g = scene.speed_mps[f], scene.speed_mps[e], scene.gap_m[k]
    h = comfort_barrier_m(g, v, u, r, cfg)
    lo_e, hi_e = a_lo[e], a_hi[e]
    a_rec = np.minimum(np.maximum(-b, lo_e), hi_e)
    target = (1.0 - sched.decay(r)) * h
    unsafe = h < 0.0
    if unsafe.any():
        at_rec = comfort_next_barrier_m(g, v, u, a_rec, r, cfg)
        target = np.where(unsafe, np.minimum(0.0, at_rec), target)
    # The follower's comfortable response over the step: next speed and travel.
    a_f = np.maximum(-b, -v / dt)
    v_next = np.maximum(v + a_f * dt, 0.0)
    b0 = g + u * dt - (v * dt + a_f * half_dt2) - d0 - tau * v_next  # B' at a = 0
    bound_b = (target - b0) / half_dt2  # B'(a) = b0 + a dt²/2 >= target
    # A'(a) = b0 + a dt²/2 - v'²/(2b) + u'²/(2b); with w = u' = u + a dt >= 0:
    # w²/(2b) + w dt/2 + q = 0 at A' = target, q = b0 - u dt/2 - v'²/(2b) - target.
    q = b0 - 0.5 * u * dt - v_next * v_next / (2.0 * b) - target
    disc = 0.25 * dt * dt - 2.0 * q / b
    root = b * (-0.5 * dt + np.sqrt(np.maximum(disc, 0.0)))  # larger root in w
    bound_a = np.where(disc >= 0.0, (root - u) / dt, -np.inf)
    bound = np.minimum(np.maximum(np.maximum(bound_a, bound_b), lo_e), hi_e)
    return ComfortBounds(pair=k, vehicle=e, bound_mps2=bound, barrier_m=h)

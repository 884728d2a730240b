"""Compiled (numba) body of :func:`rarl_safe.shield.barrier.build_rows`.

At control rate on tens of relations the numpy version's cost was its ~60 calls, not the
arithmetic; this kernel does one pass over the relations. It performs the numpy version's
floating-point operations in the same order, operand by operand (no fused multiply-add, no
reassociation: numba's default, not ``fastmath``), so the rows are the same bit for bit
(``tests/shield/reference_rows.py`` keeps the numpy version; ``tests/shield/test_rows_kernel.py``
compares them). numpy's ``maximum`` / ``minimum`` are ``shield._np_ops``'s (NaN and ties,
zeros' signs included, as numpy resolves them).

The risk schedule (``d0``, ``tau``, ``gamma`` per vehicle) is evaluated by the caller with
numpy, element by element as before, and read here per relation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from rarl_safe.shield._np_ops import np_max, np_min


@njit(cache=True)
def rows_kernel(pairs: Any, speed: Any, gap: Any, controlled: Any, joint: Any, a_lo: Any,
                a_hi: Any, d0_all: Any, tau_all: Any, decay_all: Any, dt: float, bf2: float,
                bl2: float) -> Any:  # pragma: no cover - compiled
    """(pair, follower, leader, kappa, bound, active, h): the rows of ``build_rows`` in its
    order (relations with an undecided leader, then the joint ones' two rows, each block in
    relation order) and each active relation's barrier value."""
    m = pairs.shape[0]
    n_active = 0
    n_joint = 0
    for k in range(m):
        if controlled[pairs[k, 0]]:
            n_active += 1
            if joint[k]:
                n_joint += 1
    n_single = n_active - n_joint
    n_rows = n_single + 2 * n_joint
    half_dt2 = 0.5 * dt * dt
    worst_speed = bl2 * 0.5 * dt  # a leader this fast brakes at B_L through the whole step
    worst_full = bl2 * 0.5 * half_dt2
    active = np.empty(n_active, dtype=np.int64)
    h_out = np.empty(n_active)
    pair = np.empty(n_rows, dtype=np.int64)
    follower = np.empty(n_rows, dtype=np.int64)
    leader = np.empty(n_rows, dtype=np.int64)
    kappa = np.empty(n_rows)
    bound = np.empty(n_rows)
    # first pass: barrier values (whether every relation starts safe decides the rows' form
    # in the numpy version; the element-wise form below gives the same values either way)
    a = 0
    for k in range(m):
        f = pairs[k, 0]
        if not controlled[f]:
            continue
        lead = pairs[k, 1]
        v = speed[f]
        u = speed[lead] if lead >= 0 else 0.0
        tau_v = tau_all[f] * v
        lead_term = u * u / bl2
        brake = v * v / bf2 - lead_term
        h_out[a] = gap[k] - d0_all[f] - tau_v - np_max(brake, 0.0)
        active[a] = k
        a += 1
    i_single = 0
    i_joint = n_single
    for a in range(n_active):
        k = active[a]
        f = pairs[k, 0]
        lead = pairs[k, 1]
        v = speed[f]
        u = speed[lead] if lead >= 0 else 0.0
        g = gap[k]
        d0 = d0_all[f]
        tau = tau_all[f]
        tau_v = tau * v
        lead_term = u * u / bl2
        h = h_out[a]
        lo_f = a_lo[f]
        v_lo = v + lo_f * dt
        slope = (v_lo + v + a_hi[f] * dt) * dt
        alpha_b = half_dt2 + tau * dt
        alpha_a = alpha_b + slope / bf2
        base = g - v * dt - d0 - tau_v
        const_a = base - (v_lo * v_lo - slope * lo_f) / bf2
        target = (1.0 - decay_all[f]) * h
        unsafe = not h >= 0.0
        if not joint[k]:
            worst_travel = u * dt - worst_full if u >= worst_speed else lead_term
            ca = const_a + lead_term
            cb = base + worst_travel
            rhs_a = target
            rhs_b = target
            if unsafe:
                rhs_a = np_min(0.0, ca - alpha_a * lo_f)
                rhs_b = np_min(0.0, cb - alpha_b * lo_f)
            pair[i_single] = k
            follower[i_single] = f
            leader[i_single] = -1
            kappa[i_single] = 0.0
            bound[i_single] = np_min((ca - rhs_a) / alpha_a, (cb - rhs_b) / alpha_b)
            i_single += 1
        else:
            lo_l = a_lo[lead]
            u_lo = u + lo_l * dt
            beta_a = half_dt2 + u_lo * dt / (0.5 * bl2)
            ca_j = const_a + u * dt + (u_lo * u_lo - 2.0 * u_lo * dt * lo_l) / bl2
            cb_j = base + u * dt
            rhs_aj = target
            rhs_bj = target
            if unsafe:
                rhs_aj = np_min(0.0, ca_j - alpha_a * lo_f + beta_a * lo_l)
                rhs_bj = np_min(0.0, cb_j - alpha_b * lo_f + half_dt2 * lo_l)
            i2 = i_joint + n_joint
            pair[i_joint] = k
            pair[i2] = k
            follower[i_joint] = f
            follower[i2] = f
            leader[i_joint] = lead
            leader[i2] = lead
            kappa[i_joint] = beta_a / alpha_a
            kappa[i2] = half_dt2 / alpha_b
            bound[i_joint] = (ca_j - rhs_aj) / alpha_a
            bound[i2] = (cb_j - rhs_bj) / alpha_b
            i_joint += 1
    return pair, follower, leader, kappa, bound, active, h_out

"""The numpy implementation of ``barrier.build_rows`` before its compiled kernel
(``rarl_safe/shield/_rows_kernel.py``), kept as the reference the kernel must equal bit for
bit (tests/shield/test_rows_kernel.py)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield._fast import indices, with_zero
from rarl_safe.shield.barrier import Rows, RowSet
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.scene import Scene

FloatArray = NDArray[np.float64]


def build_rows_numpy(
    scene: Scene,
    risk: FloatArray,
    a_lo: FloatArray,
    a_hi: FloatArray,
    joint: NDArray[np.bool_],
    cfg: ShieldConfig,
) -> RowSet:
    """Linear, conservative rows of ``h(x_next) >= (1 - gamma) h(x)`` for every relation.

    ``joint[k]`` marks relations whose leader's acceleration is a decision variable
    (a controlled leader); the others assume the leader's worst case, braking at
    ``B_L``. Relations that start unsafe (``h < 0``) get the recovery row: back into
    the safe set within the step when the bounds allow, otherwise nothing weaker
    than what maximum braking achieves. This is the hot path: few numpy calls.
    """
    dt, bf2, bl2 = cfg.dt_s, 2.0 * cfg.brake_mps2, 2.0 * cfg.leader_brake
    half_dt2 = 0.5 * dt * dt
    sched = cfg.risk
    active = indices(scene.controlled[scene.pairs[:, 0]])
    f = scene.pairs[active, 0]
    lead = scene.pairs[active, 1]
    v = scene.speed_mps[f]
    u = with_zero(scene.speed_mps)[lead]  # obstacle (-1) reads speed 0
    g = scene.gap_m[active]
    r = risk[f]
    d0 = sched.standstill_gap(r)
    tau = sched.response_time(r)
    tau_v = tau * v
    lead_term = u * u / bl2
    h = g - d0 - tau_v - np.maximum(v * v / bf2 - lead_term, 0.0)

    lo_f = a_lo[f]
    v_lo = v + lo_f * dt
    slope = (v_lo + v + a_hi[f] * dt) * dt  # chord of (v + a dt)^2 on [a_lo, a_hi]: exact at ends
    alpha_b = half_dt2 + tau * dt
    alpha_a = alpha_b + slope / bf2
    base = g - v * dt - d0 - tau_v
    const_a = base - (v_lo * v_lo - slope * lo_f) / bf2
    target = (1.0 - sched.decay(r)) * h
    safe = h >= 0.0
    all_safe = np.count_nonzero(safe) == safe.shape[0]

    is_joint = joint[active]
    kj = indices(is_joint)
    ks = indices(~is_joint) if kj.size else np.arange(active.size)

    # Leader not decided here: worst case, braking at B_L (stop inside the step if need be).
    us, los = u[ks], lo_f[ks]
    worst_travel = np.where(us >= bl2 * 0.5 * dt, us * dt - bl2 * 0.5 * half_dt2, lead_term[ks])
    ca, cb = const_a[ks] + lead_term[ks], base[ks] + worst_travel
    aa, ab = alpha_a[ks], alpha_b[ks]
    rhs = target[ks]
    if all_safe:
        bound_s = np.minimum((ca - rhs) / aa, (cb - rhs) / ab)
    else:
        unsafe = ~safe[ks]
        rhs_a = np.where(unsafe, np.minimum(0.0, ca - aa * los), rhs)
        rhs_b = np.where(unsafe, np.minimum(0.0, cb - ab * los), rhs)
        bound_s = np.minimum((ca - rhs_a) / aa, (cb - rhs_b) / ab)
    if kj.size == 0:
        rows = Rows(
            pair=active,
            follower=f,
            leader=np.zeros(active.size, dtype=np.int64) - 1,
            kappa=np.zeros(active.size),
            bound=bound_s,
        )
        return RowSet(rows=rows, active_pair=active, barrier_active_m=h)

    # Leader decided jointly: exact travel u dt + a dt^2/2, and the tangent of u'^2 at the
    # leader's fallback (a lower bound of the convex term: conservative, exact there).
    lj, uj = lead[kj], u[kj]
    lo_l = a_lo[lj]
    u_lo = uj + lo_l * dt
    beta_a = half_dt2 + u_lo * dt / (0.5 * bl2)
    ca_j = const_a[kj] + uj * dt + (u_lo * u_lo - 2.0 * u_lo * dt * lo_l) / bl2
    cb_j = base[kj] + uj * dt
    aa_j, ab_j = alpha_a[kj], alpha_b[kj]
    rhs_aj = rhs_bj = target[kj]
    if not all_safe:
        unsafe_j = ~safe[kj]
        lo_fj = lo_f[kj]
        rhs_aj = np.where(unsafe_j, np.minimum(0.0, ca_j - aa_j * lo_fj + beta_a * lo_l), rhs_aj)
        rhs_bj = np.where(unsafe_j, np.minimum(0.0, cb_j - ab_j * lo_fj + half_dt2 * lo_l), rhs_bj)
    rows = Rows(
        pair=np.concatenate([active[ks], active[kj], active[kj]]),
        follower=np.concatenate([f[ks], f[kj], f[kj]]),
        leader=np.concatenate([np.zeros(ks.size, dtype=np.int64) - 1, lj, lj]),
        kappa=np.concatenate([np.zeros(ks.size), beta_a / aa_j, half_dt2 / ab_j]),
        bound=np.concatenate([bound_s, (ca_j - rhs_aj) / aa_j, (cb_j - rhs_bj) / ab_j]),
    )
    return RowSet(rows=rows, active_pair=active, barrier_active_m=h)

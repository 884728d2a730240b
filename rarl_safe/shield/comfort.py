"""Comfort bound: how hard a controlled vehicle may brake in front of a human follower.

After a lane change the ego becomes the leader of a human in the target lane. Admission
checked that follower against the ego's nominal profile; afterwards nothing in the
longitudinal rows stops the ego from braking harder than the human can comfortably follow
(a human follower gets no rows: it is no decision variable). A *comfort relation*
``(human follower f, controlled leader e)`` (``Scene.comfort``) bounds the ego's command
from below instead (docs/constraints/comfort.md).

The relation uses the lane-change admission's barrier with the ego's risk ``r`` and both
vehicles braking at the comfortable ``b = b_c(r)`` (``RiskSchedule.comfort_brake``):

    h_c = g - d0(r) - tau(r) v - max(0, v²/(2b) - u²/(2b))     (v follower, u ego)

Over one step the follower's *comfortable response* is braking at ``b`` (stopping inside
the step if it is slow: ``a_f = max(-b, -v/dt)``), the ego applies ``a``. The bound is the
smallest ``a`` with

    h_c(x_next) >= (1 - gamma(r)) h_c(x)                        if h_c(x) >= 0,
    h_c(x_next) >= min(0, h_c(x_next) at a_rec)                 otherwise (recovery),

``a_rec = max(-b, a_lo)`` (the ego braking at comfort). Both parts of ``h_c(x_next) =
min(B', A')`` increase with ``a`` on the actuation interval (``B'`` linearly, ``A'`` as a
convex quadratic in the ego's next speed), so the bound is computed exactly, without a
linearisation. On the comfort safe set the fallback lemma of docs/shield.md, with
``B_F = B_L = b`` and ``tau >= dt/2``, shows ``h_c(x_next) >= h_c(x)`` at ``a = a_rec``, so
the bound never exceeds ``a_rec``: it never asks the ego to accelerate, only to brake no
harder than some value at most as hard as comfort; in recovery the same holds by
construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rarl_safe.shield._comfort_kernel import comfort_kernel
from rarl_safe.shield.barrier import required_gap_m
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.scene import Scene

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class ComfortBounds:
    """Lower bounds ``a[vehicle] >= bound_mps2`` from the scene's comfort relations."""

    pair: IntArray
    """(E,) index into ``scene.pairs`` of each comfort relation (human follower, ego)."""
    vehicle: IntArray
    """(E,) the controlled leader (ego) whose braking is bounded."""
    bound_mps2: FloatArray
    """(E,) smallest admissible command of the ego [m/s^2], inside its actuation interval."""
    barrier_m: FloatArray
    """(E,) comfort barrier ``h_c`` of the relation before the step [m]."""

    def per_vehicle(self, n: int) -> FloatArray:
        """(N,) the tightest bound per vehicle, -inf where it has none."""
        out = np.full(n, -np.inf)
        np.maximum.at(out, self.vehicle, self.bound_mps2)
        return out


def comfort_barrier_m(
    gap_m: ArrayLike, follower_speed_mps: ArrayLike, ego_speed_mps: ArrayLike,
    risk: ArrayLike, cfg: ShieldConfig,
) -> FloatArray:
    """h_c: the barrier of the lane-change admission's follower check (both at ``b_c(r)``)."""
    comfort = cfg.risk.comfort_brake(risk)
    need = required_gap_m(
        follower_speed_mps, ego_speed_mps, risk, cfg,
        follower_brake_mps2=comfort, leader_brake_mps2=comfort,
    )
    return np.asarray(gap_m, dtype=float) - need


def comfort_next_barrier_m(
    gap_m: ArrayLike, follower_speed_mps: ArrayLike, ego_speed_mps: ArrayLike,
    ego_accel_mps2: ArrayLike, risk: ArrayLike, cfg: ShieldConfig,
) -> FloatArray:
    """h_c after one step: the ego on ``ego_accel`` (>= its a_lo), the follower braking at
    ``b_c(r)`` (stopping inside the step if it is slow), exact ballistic kinematics."""
    dt = cfg.dt_s
    b = cfg.risk.comfort_brake(risk)
    v, u, a = (np.asarray(x, dtype=float) for x in (follower_speed_mps, ego_speed_mps,
                                                   ego_accel_mps2))
    a_f = np.maximum(-b, -v / dt)
    v_next = np.maximum(v + a_f * dt, 0.0)
    u_next = np.maximum(u + a * dt, 0.0)
    travel_e, travel_f = u * dt + 0.5 * a * dt * dt, v * dt + 0.5 * a_f * dt * dt
    gap = np.asarray(gap_m, dtype=float) + travel_e - travel_f
    return comfort_barrier_m(gap, v_next, u_next, risk, cfg)


def comfort_bounds(
    scene: Scene, risk: FloatArray, a_lo: FloatArray, a_hi: FloatArray, cfg: ShieldConfig
) -> ComfortBounds | None:
    """The exact lower bounds of the scene's comfort relations, or None if it has none.

    Only relations with an uncontrolled follower and a controlled leader count (a controlled
    follower keeps its own barrier rows, jointly with the ego). One compiled pass
    (``shield._comfort_kernel``) with the operations of the numpy version kept in
    tests/shield/reference_comfort.py."""
    ctrl = scene.controlled
    r = np.where(ctrl, risk, 0.0)  # the egos' risk (uncontrolled vehicles' is never read)
    sched = cfg.risk
    pair, vehicle, bound, h = comfort_kernel(
        scene.pairs, scene.gap_m, scene.speed_mps, ctrl, scene.comfort, a_lo, a_hi,
        sched.comfort_brake(r), sched.standstill_gap(r), sched.response_time(r),
        sched.decay(r), cfg.dt_s)
    if pair.size == 0:
        return None
    return ComfortBounds(pair=pair, vehicle=vehicle, bound_mps2=bound, barrier_m=h)

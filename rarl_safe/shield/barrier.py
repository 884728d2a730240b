"""Braking-aware barrier, exact one-step kinematics and the linear QP rows.

Notation (docs/shield.md has the derivation): follower speed ``v``, leader speed
``u``, gap ``g``, follower braking ``B_F = -accel_min``, assumed leader braking
``B_L >= B_F``, risk-scheduled standstill gap ``d0(r)``, response time ``tau(r)``
and decay rate ``gamma(r)``.

    d_safe(v, u; r) = d0 + tau * v + max(0, v^2 / (2 B_F) - u^2 / (2 B_L))
    h = g - d_safe

``h >= 0`` means: even if the leader brakes at ``B_L`` now, the follower braking
at ``B_F`` stops at least ``d0 + tau * v`` behind it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rarl_safe.shield._fast import with_false, with_zero
from rarl_safe.shield._rows_kernel import rows_kernel
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.scene import Scene

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


def required_gap_m(
    follower_speed_mps: ArrayLike,
    leader_speed_mps: ArrayLike,
    risk: ArrayLike,
    cfg: ShieldConfig,
    follower_brake_mps2: ArrayLike | None = None,
    leader_brake_mps2: ArrayLike | None = None,
) -> FloatArray:
    """d_safe(v, u; r) [m], vectorised with numpy broadcasting.

    The braking of follower and leader default to ``B_F`` and ``B_L``; the lane-change check
    passes a human follower's comfortable braking and the controlled ego's own ``B_F``.
    """
    v = np.asarray(follower_speed_mps, dtype=float)
    u = np.asarray(leader_speed_mps, dtype=float)
    r = np.asarray(risk, dtype=float)
    b_f = cfg.brake_mps2 if follower_brake_mps2 is None else np.asarray(follower_brake_mps2)
    b_l = cfg.leader_brake if leader_brake_mps2 is None else np.asarray(leader_brake_mps2)
    braking = v * v / (2.0 * b_f) - u * u / (2.0 * b_l)
    return cfg.risk.standstill_gap(r) + cfg.risk.response_time(r) * v + np.maximum(braking, 0.0)


def barrier_m(
    gap_m: ArrayLike,
    follower_speed_mps: ArrayLike,
    leader_speed_mps: ArrayLike,
    risk: ArrayLike,
    cfg: ShieldConfig,
) -> FloatArray:
    """h = gap - d_safe [m]; non-negative on the safe set."""
    return np.asarray(gap_m, dtype=float) - required_gap_m(
        follower_speed_mps, leader_speed_mps, risk, cfg
    )


def actuation_interval(speed_mps: FloatArray, cfg: ShieldConfig) -> tuple[FloatArray, FloatArray]:
    """Admissible accelerations [a_lo, a_hi] per vehicle [m/s^2].

    ``a_lo = max(accel_min, -v / dt)`` keeps the next speed non-negative (so the
    ballistic update is exact); ``a_hi`` respects ``accel_max`` and the speed limit.
    ``a_lo`` is the fallback action: maximum braking.
    """
    dt = cfg.dt_s
    a_lo = np.maximum(cfg.accel_min_mps2, -speed_mps / dt)
    a_hi = np.minimum(cfg.accel_max_mps2, (cfg.speed_max_mps - speed_mps) / dt)
    return a_lo, np.maximum(a_hi, a_lo)


def step_exact(
    speed_mps: ArrayLike, accel_mps2: ArrayLike, dt_s: float
) -> tuple[FloatArray, FloatArray]:
    """Exact one-step kinematics under constant acceleration with a stop at zero speed.

    Returns (next speed [m/s], distance travelled [m]). A vehicle that would reach
    zero speed inside the step stops there and stays.
    """
    v = np.asarray(speed_mps, dtype=float)
    a = np.asarray(accel_mps2, dtype=float)
    v_next = v + a * dt_s
    stops = v_next < 0.0
    safe_a = np.where(stops, a, 1.0)  # avoid 0-division where unused
    dist = np.where(stops, v * v / (2.0 * np.abs(safe_a)), v * dt_s + 0.5 * a * dt_s * dt_s)
    return np.maximum(v_next, 0.0), dist


def next_barrier_exact(
    gap_m: ArrayLike,
    follower_speed_mps: ArrayLike,
    leader_speed_mps: ArrayLike,
    follower_accel_mps2: ArrayLike,
    leader_accel_mps2: ArrayLike,
    risk: ArrayLike,
    cfg: ShieldConfig,
) -> FloatArray:
    """The barrier after one step with the given actions, by exact nonlinear kinematics."""
    v_next, dist_f = step_exact(follower_speed_mps, follower_accel_mps2, cfg.dt_s)
    u_next, dist_l = step_exact(leader_speed_mps, leader_accel_mps2, cfg.dt_s)
    gap_next = np.asarray(gap_m, dtype=float) + dist_l - dist_f
    return barrier_m(gap_next, v_next, u_next, risk, cfg)


@dataclass(frozen=True)
class Rows:
    """Linear rows ``a[follower] - kappa * a[leader] <= bound`` [m/s^2].

    One row per relation whose leader is not a decision variable (the two barrier
    conditions are merged into the tighter bound), two rows per relation between
    two controlled vehicles that are decided jointly (``leader >= 0``).
    """

    pair: IntArray
    """(R,) index into ``scene.pairs`` of the relation the row protects."""
    follower: IntArray
    """(R,) vehicle index of the follower (always controlled)."""
    leader: IntArray
    """(R,) vehicle index of the leader when it is a decision variable, else -1."""
    kappa: FloatArray
    """(R,) coefficient of the leader's acceleration, >= 0 (0 where leader is -1)."""
    bound: FloatArray
    """(R,) right-hand side [m/s^2]."""

    @property
    def size(self) -> int:
        """R, the number of rows."""
        return int(self.bound.shape[0])

    def lhs(self, accel_mps2: FloatArray) -> FloatArray:
        """Row value ``a_f - kappa * a_l`` for the full (N,) acceleration vector."""
        extended = with_zero(accel_mps2)  # index -1 reads the appended 0
        return extended[self.follower] - self.kappa * extended[self.leader]

    def violation(self, accel_mps2: FloatArray) -> FloatArray:
        """(R,) amount by which each row is violated [m/s^2] (<= 0 when satisfied)."""
        return self.lhs(accel_mps2) - self.bound


@dataclass(frozen=True)
class RowSet:
    """The rows of a scene and the per-relation barrier values they came from."""

    rows: Rows
    active_pair: IntArray
    """(K,) relations whose follower is controlled (the ones that get rows)."""
    barrier_active_m: FloatArray
    """(K,) barrier value h of each active relation [m]."""

    def barrier_m(self, n_pairs: int) -> FloatArray:
        """(M,) barrier of every relation, nan where the follower is uncontrolled."""
        out = np.full(n_pairs, np.nan)
        out[self.active_pair] = self.barrier_active_m
        return out


def joint_relations(scene: Scene) -> NDArray[np.bool_]:
    """(M,) relations between two controlled vehicles, whose leader's acceleration is a
    decision variable of the same QP (obstacles and uncontrolled leaders are not)."""
    ctrl = scene.controlled
    return ctrl[scene.pairs[:, 0]] & with_false(ctrl)[scene.pairs[:, 1]]


def build_rows(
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
    than what maximum braking achieves. This is the hot path: one compiled pass
    (``shield._rows_kernel``, the same operations as the numpy version in tests/shield).
    """
    ctrl = scene.controlled
    # the schedule per vehicle (element-wise, as per relation before); uncontrolled vehicles'
    # risk is not validated and never read: 0 keeps numpy quiet about it
    r = np.where(ctrl, risk, 0.0)
    sched = cfg.risk
    pair, follower, leader, kappa, bound, active, h = rows_kernel(
        scene.pairs, scene.speed_mps, scene.gap_m, ctrl, joint, a_lo, a_hi,
        sched.standstill_gap(r), sched.response_time(r), sched.decay(r),
        cfg.dt_s, 2.0 * cfg.brake_mps2, 2.0 * cfg.leader_brake)
    rows = Rows(pair=pair, follower=follower, leader=leader, kappa=kappa, bound=bound)
    return RowSet(rows=rows, active_pair=active, barrier_active_m=h)

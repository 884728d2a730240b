"""The shield's barrier, actuation interval, one-step kinematics and linear rows as z3 terms.

Every formula here mirrors a function of ``rarl_safe.shield`` (named in its docstring), with
the configuration's numbers as exact rationals (the decimal value of each float, see
:func:`exact`). The risk schedule is read from the configuration's own schedule functions
(:func:`schedule_line`), so a change of the schedule changes the proof obligations; a
schedule that is not of the form ``low + (high - low) r**shape`` is rejected, because the
proofs quantify over ``w = r**shape`` in [0, 1] (a bijection of [0, 1] for ``shape > 0``).
``tests/verify/test_symbolic.py`` evaluates these terms at sample points and compares them
with the shield's numpy code, so the proofs cannot drift from the implementation unseen.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np
import z3

from rarl_safe.shield.config import ShieldConfig

Term = Any  # a z3 arithmetic expression (z3's Python API is untyped)

#: Risk values at which the schedule's affine-in-``r**shape`` form is checked.
_SCHEDULE_PROBES = (0.1, 0.25, 0.5, 0.75, 0.9)


def exact(x: float) -> z3.RatNumRef:
    """The float's shortest decimal representation as an exact rational (0.1 -> 1/10).

    The proofs are about these decimal values; binary floating-point rounding in the
    shield's numpy code is not modelled (docs/verify.md, assumptions).
    """
    frac = Fraction(repr(float(x)))
    return z3.Q(frac.numerator, frac.denominator)


def z3_max(a: Term, b: Term) -> Term:
    """max(a, b) as an if-then-else term."""
    return z3.If(a >= b, a, b)


def z3_min(a: Term, b: Term) -> Term:
    """min(a, b) as an if-then-else term."""
    return z3.If(a <= b, a, b)


@dataclass(frozen=True)
class ScheduleLine:
    """A risk-scheduled margin ``low + (high - low) w`` with ``w = r**shape`` in [0, 1]."""

    low: float
    high: float

    def term(self, w: Term) -> Term:
        """The margin at schedule weight ``w`` (a z3 term)."""
        return exact(self.low) + (exact(self.high) - exact(self.low)) * w


def schedule_line(fn: Callable[[float], Any], shape: float, name: str) -> ScheduleLine:
    """Read a margin from the shield's schedule function ``fn(risk)`` and check its form.

    ``low = fn(0)``, ``high = fn(1)``; at a few interior risks ``fn(r)`` must equal
    ``low + (high - low) r**shape``, otherwise the verifier's model does not describe the
    schedule and it refuses to prove anything about it.
    """
    low, high = float(np.asarray(fn(0.0))), float(np.asarray(fn(1.0)))
    for r in _SCHEDULE_PROBES:
        got = float(np.asarray(fn(r)))
        want = low + (high - low) * r**shape
        if not math.isclose(got, want, rel_tol=1e-12, abs_tol=1e-12):
            raise ValueError(
                f"RiskSchedule.{name}({r}) = {got} is not low + (high - low) r**shape = {want}; "
                "the verifier only covers schedules of that form"
            )
    return ScheduleLine(low, high)


class SymbolicShield:
    """z3 terms of the shield for one configuration (constants exact, states symbolic)."""

    def __init__(self, cfg: ShieldConfig) -> None:
        self.cfg = cfg
        sched = cfg.risk
        shape = float(sched.shape)
        self.shape = shape
        self.d0_line = schedule_line(sched.standstill_gap, shape, "standstill_gap")
        self.tau_line = schedule_line(sched.response_time, shape, "response_time")
        self.gamma_line = schedule_line(sched.decay, shape, "decay")
        self.comfort_line = schedule_line(sched.comfort_brake, shape, "comfort_brake")
        # The model divides by these; z3 gives x/0 an arbitrary value, which would make a
        # proof meaningless, so such a configuration is refused outright.
        for label, positive in (
            ("dt_s", cfg.dt_s),
            ("-accel_min_mps2 (B_F)", cfg.brake_mps2),
            ("leader_brake (B_L)", cfg.leader_brake),
            ("comfort_brake_mps2 (low)", self.comfort_line.low),
            ("comfort_brake_mps2 (high)", self.comfort_line.high),
        ):
            if not positive > 0.0:
                raise ValueError(f"cannot verify: {label} = {positive} must be positive")
        self.dt = exact(cfg.dt_s)
        self.bf = exact(cfg.brake_mps2)
        self.bl = exact(cfg.leader_brake)
        self.a_min = exact(cfg.accel_min_mps2)
        self.a_max = exact(cfg.accel_max_mps2)
        self.v_max = exact(cfg.speed_max_mps)
        self.half_dt2 = self.dt * self.dt / 2

    # --- risk schedule (RiskSchedule.standstill_gap / response_time / decay / comfort_brake)
    def d0(self, w: Term) -> Term:
        """Standstill gap d0 at schedule weight w [m]."""
        return self.d0_line.term(w)

    def tau(self, w: Term) -> Term:
        """Response time tau at w [s]."""
        return self.tau_line.term(w)

    def gamma(self, w: Term) -> Term:
        """Barrier decay rate gamma at w, per step."""
        return self.gamma_line.term(w)

    def comfort(self, w: Term) -> Term:
        """Comfortable braking b_c imposed on a target-lane follower at w [m/s^2]."""
        return self.comfort_line.term(w)

    # --- barrier.required_gap_m / barrier.barrier_m
    def d_safe(
        self, v: Term, u: Term, w: Term, bf: Term | None = None, bl: Term | None = None
    ) -> Term:
        """d_safe(v, u; r) = d0 + tau v + max(0, v^2/(2 B_F) - u^2/(2 B_L)) [m]."""
        bf = self.bf if bf is None else bf
        bl = self.bl if bl is None else bl
        braking = v * v / (2 * bf) - u * u / (2 * bl)
        return self.d0(w) + self.tau(w) * v + z3_max(braking, 0)

    def barrier(self, g: Term, v: Term, u: Term, w: Term) -> Term:
        """h = g - d_safe [m]."""
        return g - self.d_safe(v, u, w)

    # --- barrier.actuation_interval
    def a_lo(self, v: Term) -> Term:
        """max(accel_min, -v/dt): the fallback (maximum braking)."""
        return z3_max(self.a_min, -v / self.dt)

    def a_hi(self, v: Term) -> Term:
        """max(a_lo, min(accel_max, (v_max - v)/dt))."""
        return z3_max(self.a_lo(v), z3_min(self.a_max, (self.v_max - v) / self.dt))

    # --- barrier.step_exact
    def step(self, v: Term, a: Term) -> tuple[Term, Term]:
        """(next speed, distance) of one step on command ``a``, stopping at zero speed."""
        v_next = v + a * self.dt
        stops = v_next < 0
        dist = z3.If(stops, v * v / (-2 * a), v * self.dt + a * self.half_dt2)
        return z3.If(stops, 0, v_next), dist

    # --- barrier.build_rows, leader not a decision variable (human leader or obstacle)
    def rows_single(self, g: Term, v: Term, u: Term, w: Term) -> dict[str, Term]:
        """Terms of the merged row ``a_f <= bound`` against a leader braking at B_L.

        Returns ``alpha_a, alpha_b, ca, cb`` (the row reads ``alpha_a a <= ca - rhs_a`` and
        ``alpha_b a <= cb - rhs_b``), the barrier ``h``, the safe-set target
        ``(1 - gamma) h``, the recovery right-hand sides and ``bound`` (the row's bound as
        the shield computes it, for the drift test).
        """
        dt, bf2, bl2 = self.dt, 2 * self.bf, 2 * self.bl
        d0, tau = self.d0(w), self.tau(w)
        lead_term = u * u / bl2
        h = g - d0 - tau * v - z3_max(v * v / bf2 - lead_term, 0)
        lo_f, hi_f = self.a_lo(v), self.a_hi(v)
        v_lo = v + lo_f * dt
        slope = (v_lo + v + hi_f * dt) * dt
        alpha_b = self.half_dt2 + tau * dt
        alpha_a = alpha_b + slope / bf2
        base = g - v * dt - d0 - tau * v
        const_a = base - (v_lo * v_lo - slope * lo_f) / bf2
        target = (1 - self.gamma(w)) * h
        worst_travel = z3.If(u >= self.bl * dt, u * dt - self.bl * self.half_dt2, lead_term)
        ca = const_a + lead_term
        cb = base + worst_travel
        rec_a = z3_min(0, ca - alpha_a * lo_f)
        rec_b = z3_min(0, cb - alpha_b * lo_f)
        rhs_a = z3.If(h >= 0, target, rec_a)
        rhs_b = z3.If(h >= 0, target, rec_b)
        bound = z3_min((ca - rhs_a) / alpha_a, (cb - rhs_b) / alpha_b)
        return {
            "h": h,
            "target": target,
            "alpha_a": alpha_a,
            "alpha_b": alpha_b,
            "ca": ca,
            "cb": cb,
            "rhs_a": rhs_a,
            "rhs_b": rhs_b,
            "bound": bound,
            "a_lo": lo_f,
            "a_hi": hi_f,
        }

    def row_single_holds(self, terms: dict[str, Term], a: Term) -> Term:
        """``a <= bound`` written without division (alpha_a, alpha_b > 0 is a lemma)."""
        return z3.And(
            terms["alpha_a"] * a <= terms["ca"] - terms["rhs_a"],
            terms["alpha_b"] * a <= terms["cb"] - terms["rhs_b"],
        )

    # --- barrier.build_rows, controlled leader decided in the same QP
    def rows_joint(self, g: Term, v: Term, u: Term, w: Term) -> dict[str, Term]:
        """Terms of the two joint rows ``alpha a_f - beta a_l <= c - rhs`` (A and B)."""
        single = self.rows_single(g, v, u, w)
        dt, bl2 = self.dt, 2 * self.bl
        tau, d0 = self.tau(w), self.d0(w)
        lo_f = single["a_lo"]
        lo_l, hi_l = self.a_lo(u), self.a_hi(u)
        u_lo = u + lo_l * dt
        beta_a = self.half_dt2 + u_lo * dt / self.bl
        base = g - v * dt - d0 - tau * v
        const_a = single["ca"] - u * u / bl2  # ca of the single row less its leader term
        ca_j = const_a + u * dt + (u_lo * u_lo - 2 * u_lo * dt * lo_l) / bl2
        cb_j = base + u * dt
        aa, ab, h, target = single["alpha_a"], single["alpha_b"], single["h"], single["target"]
        rec_a = z3_min(0, ca_j - aa * lo_f + beta_a * lo_l)
        rec_b = z3_min(0, cb_j - ab * lo_f + self.half_dt2 * lo_l)
        return {
            "h": h,
            "target": target,
            "alpha_a": aa,
            "alpha_b": ab,
            "beta_a": beta_a,
            "beta_b": self.half_dt2,
            "ca": ca_j,
            "cb": cb_j,
            "rhs_a": z3.If(h >= 0, target, rec_a),
            "rhs_b": z3.If(h >= 0, target, rec_b),
            "a_lo": lo_f,
            "a_hi": single["a_hi"],
            "a_lo_leader": lo_l,
            "a_hi_leader": hi_l,
        }

    def row_joint_holds(self, terms: dict[str, Term], a_f: Term, a_l: Term) -> Term:
        """Both joint rows at (a_f, a_l), without division."""
        return z3.And(
            terms["alpha_a"] * a_f - terms["beta_a"] * a_l <= terms["ca"] - terms["rhs_a"],
            terms["alpha_b"] * a_f - terms["beta_b"] * a_l <= terms["cb"] - terms["rhs_b"],
        )

    # --- comfort.comfort_next_barrier_m (a human follower behind a controlled ego)
    def comfort_next(self, g: Term, v: Term, u: Term, a: Term, w: Term) -> tuple[Term, Term]:
        """(h_c(x'), gap') after one step: the follower brakes at b_c(r) (stopping inside the
        step if slow), the ego on ``a >= a_lo(u)``; h_c is d_safe with both at b_c(r)."""
        dt, b = self.dt, self.comfort(w)
        a_f = z3_max(-b, -v / dt)
        v_next = v + a_f * dt
        u_next = u + a * dt
        gap = g + u * dt + a * self.half_dt2 - (v * dt + a_f * self.half_dt2)
        return gap - self.d_safe(v_next, u_next, w, bf=b, bl=b), gap

    def comfort_recovery_accel(self, u: Term, w: Term) -> Term:
        """a_rec = min(max(-b_c, a_lo), a_hi): the ego braking at comfort."""
        return z3_min(z3_max(-self.comfort(w), self.a_lo(u)), self.a_hi(u))


def value(term: Term, subs: dict[Any, float]) -> float:
    """Evaluate a z3 term at numbers (exact rational arithmetic, then a float)."""
    pairs = [(var, exact(x)) for var, x in subs.items()]
    out = z3.simplify(z3.substitute(term, *pairs))
    if z3.is_rational_value(out):
        return float(Fraction(out.numerator_as_long(), out.denominator_as_long()))
    if z3.is_algebraic_value(out):
        return float(out.approx(20).as_fraction())
    raise ValueError(f"term did not evaluate to a number: {out}")

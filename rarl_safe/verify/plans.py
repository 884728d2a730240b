"""Proof plans shared by the lemmas: invariance and the CBF condition of one relation.

A plan is a list of obligations whose conjunction implies a lemma's statement (engine.py):
the leader abstraction (its next state enters only through travel and speed), the split
h = min(A, B) of the barrier's max(0, ...) branch, the chord/tangent lower bounds of the
rows, and the decay step. See docs/verify.md, "How the lemmas are decided".
"""

from __future__ import annotations

from typing import Any

import z3

from rarl_safe.verify.engine import Obligation
from rarl_safe.verify.symbolic import SymbolicShield, Term, z3_min

CHORD = (
    "the exact next barrier minus the row's linear value is (chord - parabola)/(2 B_F) plus, "
    "for a controlled leader, (parabola - tangent)/(2 B_L), both >= 0 (obligations A and B); "
    "the rows put the linear values above (1 - gamma) h (rows); h = min(A, B) exactly (min)"
)


class Vars:
    def __init__(self, prefix: str = "") -> None:
        p = prefix
        self.v, self.u, self.g, self.w = z3.Reals(
            f"{p}follower_speed_mps {p}leader_speed_mps {p}gap_m {p}risk_weight"
        )
        self.a, self.al = z3.Reals(f"{p}follower_accel_mps2 {p}leader_accel_mps2")

    def named(self, *names: str) -> dict[str, Term]:
        return {str(getattr(self, n)): getattr(self, n) for n in names}


def box_of(S: SymbolicShield, x: Vars, leader: str) -> list[Any]:
    box = [x.v >= 0, x.v <= S.v_max, x.g >= 0, x.w >= 0, x.w <= 1]
    if leader == "human":
        return [*box, x.u >= 0]
    if leader == "controlled":
        return [*box, x.u >= 0, x.u <= S.v_max]
    return box


def decay_plan(
    S: SymbolicShield,
    name: str,
    premises: list[Any],
    interval: list[Any],
    rows_ok: list[Any],
    a_next: Term,
    b_next: Term,
    hn: Term,
    lin_a: Term,
    lin_b: Term,
    target: Term,
    names: dict[str, Term],
    w: Term,
) -> list[Obligation]:
    """Obligations whose conjunction gives h(x') >= (1 - gamma) h(x).

    ``premises`` hold the box, the safe-set premise and the leader facts; ``interval`` the
    actuation intervals; ``rows_ok`` the rows. A(x') and B(x') are the two branches of
    h = min(A, B); ``lin_*`` the rows' linear values of them.
    """
    pa, pb, pla, plb, pt, ph = z3.Reals(f"{name}_A {name}_B {name}_LA {name}_LB {name}_T {name}_h")
    return [
        Obligation(
            f"{name}: A(x') >= linear row value",
            [*premises, *interval],
            a_next >= lin_a,
            names,
            risk_weight=w,
        ),
        Obligation(
            f"{name}: B(x') >= linear row value",
            [*premises, *interval],
            b_next >= lin_b,
            names,
            risk_weight=w,
        ),
        Obligation(
            f"{name}: rows put both linear values above (1 - gamma) h",
            [*premises, *interval, *rows_ok],
            z3.And(lin_a >= target, lin_b >= target),
            names,
            risk_weight=w,
        ),
        Obligation(
            f"{name}: h(x') = min(A(x'), B(x'))",
            [*premises, *interval],
            hn == z3_min(a_next, b_next),
            names,
            risk_weight=w,
        ),
        Obligation(
            f"{name}: chain",
            [pa >= pla, pb >= plb, pla >= pt, plb >= pt, ph == z3_min(pa, pb)],
            ph >= pt,
            {},
        ),
    ]


def branches(S: SymbolicShield, x: Vars, gap_next: Term, vn: Term, un: Term) -> tuple[Term, Term]:
    """(A(x'), B(x')): h(x') = min(A, B)."""
    d0, tau = S.d0(x.w), S.tau(x.w)
    b_next = gap_next - d0 - tau * vn
    return b_next - vn * vn / (2 * S.bf) + un * un / (2 * S.bl), b_next


def single_relation(
    S: SymbolicShield,
    x: Vars,
    u: Term,
    name: str,
    premise: Any,
    box: list[Any],
    stationary: bool,
    goal: str = "invariance",
) -> tuple[Obligation, list[Obligation]]:
    """Invariance (``goal="invariance"``) or the CBF condition against a leader braking at B_L
    (``goal="decay"``) of a relation whose leader is not a decision variable, and a plan."""
    t = S.rows_single(x.g, x.v, u, x.w)
    interval = [x.a >= t["a_lo"], x.a <= t["a_hi"]]
    rows_ok = [S.row_single_holds(t, x.a)]
    vn, df = S.step(x.v, x.a)
    _, dlw = S.step(u, -S.bl)
    if stationary:
        un, dl = z3.RealVal(0), z3.RealVal(0)
        lead_act: list[Any] = []  # nothing moves
        names = x.named("v", "g", "w", "a")
    elif goal == "decay":
        un, dl = S.step(u, -S.bl)
        lead_act = []  # the leader brakes at B_L: no action variable
        names = x.named("v", "u", "g", "w", "a")
    else:
        un, dl = S.step(u, x.al)
        lead_act = [x.al >= -S.bl]
        names = x.named("v", "u", "g", "w", "a", "al")
    hn = S.barrier(x.g + dl - df, vn, un, x.w)
    derived = {
        "barrier_m": t["h"],
        "row_bound_mps2": t["bound"],
        "next_barrier_m": hn,
        "fallback_mps2": t["a_lo"],
    }
    fallback = S.row_single_holds(t, t["a_lo"])
    statement, violation = (
        (z3.And(fallback, hn >= 0), hn)
        if goal == "invariance"
        else (hn >= t["target"], hn - t["target"])
    )
    direct = Obligation(
        name,
        [*box, premise, *interval, *rows_ok, *lead_act],
        statement,
        names,
        derived,
        violation=violation,
        risk_weight=x.w,
    )
    # Plan: the leader's next state enters only through (distance D, speed U); every leader
    # action >= -B_L gives D >= travel at B_L and D + U^2/(2 B_L) >= u^2/(2 B_L)
    # (leader_worst_case), so it suffices to prove the condition for all such (D, U).
    big_d, big_u = z3.Reals(f"{name}_leader_distance_m {name}_leader_next_speed_mps")
    facts = [big_u >= 0, big_d >= dlw, big_d + big_u * big_u / (2 * S.bl) >= u * u / (2 * S.bl)]
    if stationary:
        facts = [big_u == 0, big_d == 0]
    a_next, b_next = branches(S, x, x.g + big_d - df, vn, big_u)
    hn_abs = S.barrier(x.g + big_d - df, vn, big_u, x.w)
    lin_a, lin_b = t["ca"] - t["alpha_a"] * x.a, t["cb"] - t["alpha_b"] * x.a
    plan = decay_plan(
        S,
        name,
        [*box, premise, *facts],
        interval,
        rows_ok,
        a_next,
        b_next,
        hn_abs,
        lin_a,
        lin_b,
        t["target"],
        names,
        x.w,
    )
    if goal == "invariance":
        plan += _invariance_obligations(
            name, [*box, premise], fallback, t["target"], names, x.w, "the row"
        )
    return direct, plan


def joint_relation(
    S: SymbolicShield, x: Vars, name: str, premise: Any, box: list[Any], goal: str
) -> tuple[Obligation, list[Obligation]]:
    """Relation between two controlled vehicles decided in one QP: invariance or the CBF
    condition (``goal`` "invariance" or "decay"), with its plan."""
    t = S.rows_joint(x.g, x.v, x.u, x.w)
    interval = [
        x.a >= t["a_lo"],
        x.a <= t["a_hi"],
        x.al >= t["a_lo_leader"],
        x.al <= t["a_hi_leader"],
    ]
    rows_ok = [S.row_joint_holds(t, x.a, x.al)]
    vn, df = S.step(x.v, x.a)
    un, dl = S.step(x.u, x.al)
    a_next, b_next = branches(S, x, x.g + dl - df, vn, un)
    hn = S.barrier(x.g + dl - df, vn, un, x.w)
    lin_a = t["ca"] - t["alpha_a"] * x.a + t["beta_a"] * x.al
    lin_b = t["cb"] - t["alpha_b"] * x.a + t["beta_b"] * x.al
    names = x.named("v", "u", "g", "w", "a", "al")
    derived = {
        "barrier_m": t["h"],
        "next_barrier_m": hn,
        "fallback_mps2": t["a_lo"],
        "leader_fallback_mps2": t["a_lo_leader"],
    }
    fallback = S.row_joint_holds(t, t["a_lo"], t["a_lo_leader"])
    if goal == "invariance":
        statement, violation = z3.And(fallback, hn >= 0), hn
    else:
        statement, violation = hn >= t["target"], hn - t["target"]
    direct = Obligation(
        name,
        [*box, premise, *interval, *rows_ok],
        statement,
        names,
        derived,
        violation=violation,
        risk_weight=x.w,
    )
    plan = decay_plan(
        S,
        name,
        [*box, premise],
        interval,
        rows_ok,
        a_next,
        b_next,
        hn,
        lin_a,
        lin_b,
        t["target"],
        names,
        x.w,
    )
    if goal == "invariance":
        plan += _invariance_obligations(
            name, [*box, premise], fallback, t["target"], names, x.w, "both rows"
        )
    return direct, plan


def _invariance_obligations(
    name: str, hyps: list[Any], fallback: Any, target: Any, names: dict[str, Any], w: Any,
    rows: str,
) -> list[Obligation]:
    """The two obligations an invariance plan adds to its decay plan: the fallback satisfies
    ``rows``, and the decay target ``(1 - gamma) h`` is non-negative on the safe set."""
    return [
        Obligation(f"{name}: fallback satisfies {rows}", hyps, fallback, names, risk_weight=w),
        Obligation(f"{name}: (1 - gamma) h >= 0 on the safe set", hyps, target >= 0, names,
                   risk_weight=w),
    ]

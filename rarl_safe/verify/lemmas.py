"""The lemmas of ``rarl-safe verify``, built from the shield's own formulas.

One relation at a time: a follower (speed ``v`` in [0, v_max], controlled), its leader
(a human vehicle at any speed ``u >= 0`` doing anything down to braking at ``B_L``, a
controlled vehicle in [0, v_max] decided in the same QP, or a stationary obstacle), the
gap ``g >= 0`` and the follower's risk through ``w = r**shape`` in [0, 1]. Every
quantifier ranges over that whole box; the actions over everything the QP may return (the
actuation interval and the relation's rows). docs/verify.md states each lemma in words.
"""

from __future__ import annotations

import z3

from rarl_safe.verify.engine import Lemma, Obligation
from rarl_safe.verify.plans import CHORD, Vars, box_of, joint_relation, single_relation
from rarl_safe.verify.symbolic import SymbolicShield


def longitudinal_lemmas(S: SymbolicShield) -> list[Lemma]:
    """Row well-posedness, fallback feasibility, conservativeness and invariance."""
    x = Vars()
    hum, ctl = box_of(S, x, "human"), box_of(S, x, "controlled")
    ts = S.rows_single(x.g, x.v, x.u, x.w)
    tj = S.rows_joint(x.g, x.v, x.u, x.w)
    t_obs = S.rows_single(x.g, x.v, z3.RealVal(0), x.w)
    names = x.named("v", "u", "g", "w")
    out = [
        Lemma(
            "rows_well_posed",
            "a_lo <= a_hi; every row's coefficient of a_f is positive and kappa >= 0 (the rows may "
            "be divided by it, and the closed form's lattice argument holds)",
            Obligation(
                "rows_well_posed",
                hum,
                z3.And(
                    ts["a_lo"] <= ts["a_hi"],
                    ts["alpha_a"] > 0,
                    ts["alpha_b"] > 0,
                    tj["beta_a"] >= 0,
                ),
                names,
                risk_weight=x.w,
            ),
        )
    ]
    lemmas = [
        (
            "fallback_feasible_vehicle",
            "h >= 0 => maximum braking a_lo satisfies the row against a human leader",
            hum,
            ts,
            "single",
        ),
        (
            "fallback_feasible_obstacle",
            "h >= 0 => a_lo satisfies the row against a stationary obstacle",
            box_of(S, x, "obstacle"),
            t_obs,
            "single",
        ),
        (
            "fallback_feasible_joint",
            "h >= 0 => the joint fallback (both vehicles at a_lo) "
            "satisfies both rows between two controlled vehicles",
            ctl,
            tj,
            "joint",
        ),
    ]
    for name, text, box, t, kind in lemmas:
        holds = (
            S.row_single_holds(t, t["a_lo"])
            if kind == "single"
            else S.row_joint_holds(t, t["a_lo"], t["a_lo_leader"])
        )
        out.append(
            Lemma(
                name,
                text,
                Obligation(
                    name, [*box, t["h"] >= 0], holds, names, {"barrier_m": t["h"]}, risk_weight=x.w
                ),
            )
        )
    out.append(
        Lemma(
            "recovery_fallback_feasible",
            "h < 0 (a relation outside its safe set) => a_lo satisfies the recovery rows (single "
            "and joint), so the QP stays feasible there too",
            Obligation(
                "recovery_fallback_feasible",
                [*hum, ts["h"] < 0],
                z3.And(
                    S.row_single_holds(ts, ts["a_lo"]),
                    z3.Implies(
                        x.u <= S.v_max, S.row_joint_holds(tj, tj["a_lo"], tj["a_lo_leader"])
                    ),
                ),
                names,
                risk_weight=x.w,
            ),
        )
    )
    un, dl = S.step(x.u, x.al)
    unw, dlw = S.step(x.u, -S.bl)
    worst_row = z3.If(x.u >= S.bl * S.dt, x.u * S.dt - S.bl * S.half_dt2, x.u * x.u / (2 * S.bl))
    out.append(
        Lemma(
            "leader_worst_case",
            "any leader action >= -B_L (exact step, stop at 0) travels at least as far as braking "
            "at B_L and leaves travel + u'^2/(2 B_L) >= u^2/(2 B_L); the rows' leader terms are "
            "exactly those of braking at B_L",
            Obligation(
                "leader_worst_case",
                [x.u >= 0, x.al >= -S.bl],
                z3.And(
                    un >= 0,
                    dl >= dlw,
                    dl + un * un / (2 * S.bl) >= x.u * x.u / (2 * S.bl),
                    dlw == worst_row,
                    dlw + unw * unw / (2 * S.bl) == x.u * x.u / (2 * S.bl),
                ),
                x.named("u", "al"),
            ),
        )
    )
    direct, plan = single_relation(
        S, x, x.u, "conservative_row_vehicle", ts["h"] >= 0, hum, stationary=False, goal="decay"
    )
    out.append(
        Lemma(
            "conservative_row_vehicle",
            "a command satisfying the linear row satisfies the nonlinear discrete-time condition "
            "h(x') >= (1 - gamma) h(x) against a human leader braking at B_L",
            direct,
            plan,
            "plan: " + CHORD,
            ("leader_worst_case",),
        )
    )
    direct, plan = joint_relation(S, x, "conservative_row_joint", tj["h"] >= 0, ctl, "decay")
    out.append(
        Lemma(
            "conservative_row_joint",
            "commands of two controlled vehicles satisfying "
            "both joint rows satisfy h(x') >= (1 - gamma) h(x) (chord and tangent are "
            "lower bounds)",
            direct,
            plan,
            "plan: " + CHORD,
        )
    )
    direct, plan = single_relation(
        S, x, x.u, "invariance_vehicle", ts["h"] >= 0, hum, stationary=False
    )
    out.append(
        Lemma(
            "invariance_vehicle",
            "h(x) >= 0, any command the QP may return, any human leader action "
            ">= -B_L => h(x') >= 0 (and the fallback stays feasible)",
            direct,
            plan,
            "plan: fallback; h' >= (1-gamma) h for every leader (distance, speed) no worse than "
            "braking at B_L (leader_worst_case); (1-gamma) h >= 0",
            ("leader_worst_case",),
        )
    )
    direct, plan = single_relation(
        S,
        x,
        z3.RealVal(0),
        "invariance_obstacle",
        t_obs["h"] >= 0,
        box_of(S, x, "obstacle"),
        stationary=True,
    )
    out.append(
        Lemma(
            "invariance_obstacle",
            "h(x) >= 0 behind a stationary obstacle, any command the QP may return => h(x') >= 0",
            direct,
            plan,
            "plan: fallback; h' >= (1-gamma) h; (1-gamma) h >= 0",
        )
    )
    direct, plan = joint_relation(S, x, "invariance_joint", tj["h"] >= 0, ctl, "invariance")
    out.append(
        Lemma(
            "invariance_joint",
            "h(x) >= 0 between two controlled vehicles, any pair "
            "of commands the joint QP may return => h(x') >= 0",
            direct,
            plan,
            "plan: " + CHORD + "; fallback; (1-gamma) h >= 0",
        )
    )
    return out

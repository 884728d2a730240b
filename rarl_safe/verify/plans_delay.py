"""Proof plan of ``delay_invariance`` (lemmas_delay.py, docs/shield_delay.md): obligations
that are each small for z3 and whose conjunction gives the statement, and the z3 terms both
modules share (the exact step over part of a step, braking at ``B_L``, the sensing bounds)."""

from __future__ import annotations

from typing import Any

import z3

from rarl_safe.verify.engine import Obligation
from rarl_safe.verify.symbolic import SymbolicShield, Term, exact, z3_max, z3_min


def step_for(v: Term, a: Term, sigma: Term) -> tuple[Term, Term]:
    """(speed, distance) after ``sigma`` seconds on command ``a``, stopping at zero."""
    stops = v + a * sigma < 0
    return (z3.If(stops, 0, v + a * sigma),
            z3.If(stops, v * v / (-2 * a), v * sigma + a * sigma * sigma / 2))


def w_brake(S: SymbolicShield, u: Term, s: Term) -> Term:
    """W(u, s): distance braking at B_L for s seconds from u (delay.worst_travel_m)."""
    return z3.If(u >= S.bl * s, u * s - S.bl * s * s / 2, u * u / (2 * S.bl))


class DelayBounds:
    """The configuration's sensing bounds as exact rationals, the age in whole steps."""

    def __init__(self, S: SymbolicShield) -> None:
        sensing = S.cfg.sensing
        steps = max(sensing.delay_steps(S.cfg.dt_s, True), sensing.delay_steps(S.cfg.dt_s, False))
        self.e_g, self.e_v = exact(sensing.gap_error_m), exact(sensing.speed_error_mps)
        self.t_max = steps * S.dt
        self.steps = steps
        self.compensate = sensing.compensate


def invariance_plan(S: SymbolicShield, b: DelayBounds, box: list[Any],
                     real: tuple[Term, Term, Term], virtual: tuple[Term, Term, Term],
                     var: dict[str, Term]) -> list[Obligation]:
    """Obligations whose conjunction gives ``delay_invariance`` (its ``method`` says how)."""
    g1, v1, u1 = real
    gt, vt, ut = virtual
    dt, bl2 = S.dt, 2 * S.bl
    # 1. The virtual state is behind the real one (position, position after a braking step,
    #    stopping point) and its ego at least as fast.
    behind = z3.And(g1 >= gt, g1 + w_brake(S, u1, dt) >= gt + w_brake(S, ut, dt),
                    g1 + u1 * u1 / bl2 >= gt + ut * ut / bl2, v1 <= vt)
    # 2. On the virtual state, the rows give maximum braking or next virtual A, B >= 0.
    vg, vv, vu, va, vw = z3.Reals("dv_gap_m dv_follower_speed_mps dv_leader_speed_mps "
                                  "dv_follower_accel_mps2 dv_risk_weight")
    t = S.rows_single(z3_max(vg, 0), vv, vu, vw)
    vbox = [vv >= 0, vu >= 0, vw >= 0, vw <= 1]
    vn, dfv = step_for(vv, va, dt)
    gn = z3_max(vg, 0) + w_brake(S, vu, dt) - dfv
    un = z3_max(vu - S.bl * dt, 0)
    a_next = gn - S.d0(vw) - S.tau(vw) * vn - vn * vn / (2 * S.bf) + un * un / bl2
    b_next = gn - S.d0(vw) - S.tau(vw) * vn
    vnames = {str(x): x for x in (vg, vv, vu, va, vw)}
    lin_a, lin_b = t["ca"] - t["alpha_a"] * va, t["cb"] - t["alpha_b"] * va
    obligations = [
        *_behind_obligations(S, b, box, behind, var),
        *_row_cases(S, t, vbox, vg, va, vnames, vw),
        Obligation("delay_invariance: next virtual A >= its linear row value (chord)",
                   [*vbox, vg >= 0, va >= t["a_lo"], va <= t["a_hi"]], a_next >= lin_a, vnames,
                   risk_weight=vw),
        Obligation("delay_invariance: next virtual B >= its linear row value",
                   [*vbox, vg >= 0, va >= t["a_lo"], va <= t["a_hi"]], b_next >= lin_b, vnames,
                   risk_weight=vw),
    ]
    # 3. A next virtual state with A, B >= 0 bounds the real next barrier from below.
    rg, rv, ru, ra, rw, big_d, big_u = z3.Reals(
        "dr_gap_m dr_follower_speed_mps dr_leader_speed_mps dr_follower_accel_mps2 "
        "dr_risk_weight dr_leader_distance_m dr_leader_next_speed_mps")
    xg, xv, xu = z3.Reals("dr_virtual_gap_m dr_virtual_follower_speed_mps "
                          "dr_virtual_leader_speed_mps")
    rvn, rdf = step_for(rv, ra, dt)
    real_next = S.barrier(rg + big_d - rdf, rvn, big_u, rw)
    leader = [big_u >= 0, big_d >= w_brake(S, ru, dt),
              big_d + big_u * big_u / bl2 >= ru * ru / bl2]
    rbox = [rv >= 0, xv >= rv, ru >= 0, xu >= 0, rw >= 0, rw <= 1,
            ra >= S.a_min, rg >= xg, rg + w_brake(S, ru, dt) >= xg + w_brake(S, xu, dt),
            rg + ru * ru / bl2 >= xg + xu * xu / bl2, *leader]
    rnames = {str(x): x for x in (rg, rv, ru, ra, rw, xg, xv, xu, big_d, big_u)}
    obligations.extend(_next_bound(S, rv, xv, ra, xu))
    # 4. Maximum braking from the virtual (faster) speed never lowers the real barrier.
    obligations.append(Obligation(
        "delay_invariance: maximum braking from the virtual speed keeps the real barrier >= 0",
        [*rbox, S.barrier(rg, rv, ru, rw) >= 0, ra == S.a_lo(xv)], real_next >= 0, rnames,
        risk_weight=rw))
    # 5. The real leader's step (any speed, any action >= -B_L) is no worse than braking.
    lu, la = z3.Reals("dl_leader_speed_mps dl_leader_accel_mps2")
    lun, ldl = step_for(lu, la, dt)
    obligations.append(Obligation(
        "delay_invariance: the real leader's step is no worse than braking at B_L",
        [lu >= 0, la >= -S.bl],
        z3.And(lun >= 0, ldl >= w_brake(S, lu, dt), ldl + lun * lun / bl2 >= lu * lu / bl2),
        {str(lu): lu, str(la): la}))
    return obligations


def _next_bound(S: SymbolicShield, rv: Term, xv: Term, ra: Term, xu: Term) -> list[Obligation]:
    """Next virtual A, B >= 0 => next real barrier >= 0: the steps' monotonicity, the virtual
    leader's stopping point, a linear chain on atoms, and the barrier's monotonicity."""
    dt, bl2 = S.dt, 2 * S.bl
    rvn, rdf = step_for(rv, ra, dt)
    xvn, xdf = step_for(xv, ra, dt)
    xun = z3_max(xu - S.bl * dt, 0)
    names = {str(y): y for y in (rv, xv, ra, xu)}
    rg, xg, big_d, su, w_x, w_r, d_r, d_x, sx, sxn = z3.Reals(
        "dn_gap_m dn_virtual_gap_m dn_leader_distance_m dn_leader_stop_term_m dn_w_virtual "
        "dn_w_real dn_real_travel_m dn_virtual_travel_m dn_virtual_stop_m dn_virtual_next_stop_m")
    ru_s = z3.Real("dn_real_stop_m")
    gap_n, gap_xn = rg + big_d - d_r, xg + w_x - d_x
    chain = Obligation(
        "delay_invariance: next: linear chain (gap and stopping point)",
        [rg + w_r >= xg + w_x, big_d >= w_r, d_r <= d_x, big_d + su >= ru_s,
         rg + ru_s >= xg + sx, w_x + sxn == sx],
        z3.And(gap_n >= gap_xn, gap_n + su >= gap_xn + sxn), {})
    g, v, u, xg2, xv2, xu2, w = z3.Reals("dm_gap_m dm_follower_speed_mps dm_leader_speed_mps "
                                         "dm_virtual_gap_m dm_virtual_follower_speed_mps "
                                         "dm_virtual_leader_speed_mps dm_risk_weight")
    x_a = xg2 - S.d0(w) - S.tau(w) * xv2 - xv2 * xv2 / (2 * S.bf) + xu2 * xu2 / bl2
    x_b = xg2 - S.d0(w) - S.tau(w) * xv2
    return [
        Obligation("delay_invariance: next: the ego's steps from the real and the virtual speed",
                   [rv >= 0, xv >= rv, ra >= S.a_min], z3.And(rvn <= xvn, rdf <= xdf, rvn >= 0),
                   names),
        Obligation("delay_invariance: next: the virtual leader keeps its stopping point",
                   [xu >= 0], w_brake(S, xu, dt) + xun * xun / bl2 == xu * xu / bl2, names),
        chain,
        Obligation("delay_invariance: next: A, B >= 0 of a state behind the real one => real "
                   "barrier >= 0",
                   [v >= 0, xv2 >= v, u >= 0, xu2 >= 0, w >= 0, w <= 1, g >= xg2,
                    g + u * u / bl2 >= xg2 + xu2 * xu2 / bl2, x_a >= 0, x_b >= 0],
                   S.barrier(g, v, u, w) >= 0, {str(y): y for y in (g, v, u, xg2, xv2, xu2, w)},
                   risk_weight=w),
    ]


def _row_cases(S: SymbolicShield, t: dict[str, Term], vbox: list[Any], vg: Term, va: Term,
               vnames: dict[str, Term], vw: Term) -> list[Obligation]:
    """Rows on the virtual state (or maximum braking where its gap is negative) give maximum
    braking or both linear values >= 0: proved over the rows' coefficients as free reals (the
    coefficients' signs and the target's are separate obligations on the shield's terms)."""
    al_a, al_b, c_a, c_b, lo, h, tg, x, gap = z3.Reals(
        "dc_alpha_a dc_alpha_b dc_c_a dc_c_b dc_a_lo dc_barrier_m dc_target_m dc_accel_mps2 "
        "dc_gap_m")
    rhs_a = z3.If(h >= 0, tg, z3_min(0, c_a - al_a * lo))
    rhs_b = z3.If(h >= 0, tg, z3_min(0, c_b - al_b * lo))
    cmd = z3.If(gap < 0, x == lo,
                z3.And(x >= lo, al_a * x <= c_a - rhs_a, al_b * x <= c_b - rhs_b))
    free = {str(y): y for y in (al_a, al_b, c_a, c_b, lo, h, tg, x, gap)}
    return [
        Obligation("delay_invariance: row coefficients positive, target >= 0 on the safe set",
                   [*vbox, vg >= 0],
                   z3.And(t["alpha_a"] > 0, t["alpha_b"] > 0,
                          z3.Implies(t["h"] >= 0, t["target"] >= 0)), vnames, risk_weight=vw),
        Obligation("delay_invariance: the rows give maximum braking or linear values >= 0",
                   [al_a > 0, al_b > 0, z3.Implies(h >= 0, tg >= 0), cmd],
                   z3.Or(x <= lo, z3.And(gap >= 0, c_a - al_a * x >= 0, c_b - al_b * x >= 0)),
                   free),
    ]


def _behind_obligations(S: SymbolicShield, b: DelayBounds, box: list[Any], behind: Any,
                        var: dict[str, Term]) -> list[Obligation]:
    """The virtual state is behind the real one: directly without delay; with one step of
    age from reachability, monotonicity and the reading bound, then a linear chain."""
    if b.steps == 0:
        return [Obligation("delay_invariance: the virtual state is behind the real one",
                           box, behind, var)]
    dt, bl2 = S.dt, 2 * S.bl
    u0, b0, ev, v0, evf, a0 = z3.Reals("db_leader_speed_mps db_leader_accel_mps2 "
                                       "db_speed_error_mps db_follower_speed_mps "
                                       "db_follower_speed_error_mps db_follower_accel_mps2")
    u1, dl0 = step_for(u0, b0, dt)
    u_lo = z3_max(u0 + ev - b.e_v, 0)
    ut = z3_max(u_lo - S.bl * dt, 0)
    v1, df0 = step_for(v0, a0, dt)
    vt, dft = step_for(v0 + evf + b.e_v, a0, dt)
    names = {str(x): x for x in (u0, b0, ev, v0, evf, a0)}
    # Atoms of the chain (fresh reals standing for the terms above).
    (x_dl, x_w1, x_wr1, x_w2, x_wr2, x_wu1, x_wt, x_s0, x_slo, x_s1, x_st, x_df, x_dft, x_g0,
     x_eg) = z3.Reals("c_dl c_w1 c_wr1 c_w2 c_wr2 c_wu1 c_wt c_s0 c_slo c_s1 c_st c_df c_dft "
                      "c_g0 c_eg")
    x_gt = x_g0 + x_eg - b.e_g + x_wr1 - x_dft
    x_g1 = x_g0 + x_dl - x_df
    return [
        Obligation("delay_invariance: behind: the real leader's step (s = 0, dt, stop)",
                   [u0 >= 0, b0 >= -S.bl],
                   z3.And(dl0 >= w_brake(S, u0, dt),
                          dl0 + w_brake(S, u1, dt) >= w_brake(S, u0, 2 * dt),
                          dl0 + u1 * u1 / bl2 >= u0 * u0 / bl2), names),
        Obligation("delay_invariance: behind: the reading's lower end and its braking step",
                   [u0 >= 0, ev >= -b.e_v, ev <= b.e_v, u0 + ev >= 0],
                   z3.And(w_brake(S, u0, dt) >= w_brake(S, u_lo, dt),
                          w_brake(S, u0, 2 * dt) >= w_brake(S, u_lo, 2 * dt), u0 >= u_lo,
                          w_brake(S, u_lo, dt) + w_brake(S, ut, dt) == w_brake(S, u_lo, 2 * dt),
                          w_brake(S, u_lo, dt) + ut * ut / bl2 == u_lo * u_lo / bl2), names),
        Obligation("delay_invariance: behind: the ego's predicted speed and travel",
                   [v0 >= 0, evf >= -b.e_v, evf <= b.e_v, v0 + evf >= 0, a0 >= S.a_min],
                   z3.And(v1 <= vt, df0 <= dft), names),
        Obligation(
            "delay_invariance: behind: linear chain",
            [x_dl >= x_w1, x_w1 >= x_wr1, x_dl + x_wu1 >= x_w2, x_w2 >= x_wr2,
             x_wr1 + x_wt == x_wr2, x_dl + x_s1 >= x_s0, x_s0 >= x_slo, x_wr1 + x_st == x_slo,
             x_df <= x_dft, x_eg <= b.e_g],
            z3.And(x_g1 >= x_gt, x_g1 + x_wu1 >= x_gt + x_wt, x_g1 + x_s1 >= x_gt + x_st),
            {}),
    ]



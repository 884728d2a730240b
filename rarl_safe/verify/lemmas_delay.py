"""Lemmas of the shield under delayed and noisy readings (docs/shield_delay.md).

The sensing bounds of the configuration (:class:`rarl_safe.shield.config.SensingBounds`) are
part of the state box: every reading is up to ``T_max`` old (the larger of the two delays in
whole steps) and off by up to the gap and speed errors. ``W(u, s)`` is the distance covered
braking at ``B_L`` for ``s`` seconds from speed ``u`` (stopping at zero).

- ``delay_leader_reachable``: one (partial) step of any leader action ``>= -B_L`` followed by
  braking never ends behind braking throughout; by induction over the steps of a delay, the
  real leader stays ahead of the virtual one (braking from the reading) at every later time.
- ``delay_ego_monotone``: the exact step is monotone in the speed and in the command, so the
  ego's speed and travel predicted from an upper bound through its own commands are upper
  bounds.
- ``delay_reading_bound``: the virtual leader from the lower end of the readings is behind the
  real one at every later time, and braking from it for the age then for ``s`` is braking
  for age + s.
- ``delay_virtual_below_true``: a virtual state behind the real one in position and stopping
  point, with a faster ego, has a barrier no larger than the real one.
- ``delay_invariance``: one step of delay and the errors, the compensator's construction: from
  a real barrier ``>= 0``, any command the shield may return on the virtual scene (or maximum
  braking where the virtual gap is negative) keeps the real barrier ``>= 0``. With
  ``compensate=False`` the same statement for the shield fed the readings as if exact: z3
  refutes it.
- ``delay_no_collision_within_step``: a step between two real barriers ``>= 0`` has a
  positive gap at every instant.
"""

from __future__ import annotations

from typing import Any

import z3

from rarl_safe.verify.engine import Lemma, Obligation
from rarl_safe.verify.symbolic import SymbolicShield, Term, exact, z3_max, z3_min


def _step(v: Term, a: Term, sigma: Term) -> tuple[Term, Term]:
    """(speed, distance) after ``sigma`` seconds on command ``a``, stopping at zero."""
    stops = v + a * sigma < 0
    return (z3.If(stops, 0, v + a * sigma),
            z3.If(stops, v * v / (-2 * a), v * sigma + a * sigma * sigma / 2))


def _brake(S: SymbolicShield, u: Term, s: Term) -> Term:
    """W(u, s): distance braking at B_L for s seconds from u (delay.worst_travel_m)."""
    return z3.If(u >= S.bl * s, u * s - S.bl * s * s / 2, u * u / (2 * S.bl))


class _Bounds:
    def __init__(self, S: SymbolicShield) -> None:
        sensing = S.cfg.sensing
        steps = max(sensing.delay_steps(S.cfg.dt_s, True), sensing.delay_steps(S.cfg.dt_s, False))
        self.e_g, self.e_v = exact(sensing.gap_error_m), exact(sensing.speed_error_mps)
        self.t_max = steps * S.dt
        self.steps = steps
        self.compensate = sensing.compensate


def delay_lemmas(S: SymbolicShield) -> list[Lemma]:
    """The lemmas of the module docstring for ``S``'s configuration and sensing bounds."""
    b = _Bounds(S)
    u, a, s, sigma, v, vt = z3.Reals(
        "delay_speed_mps delay_accel_mps2 delay_horizon_s delay_sigma_s delay_ego_speed_mps "
        "delay_ego_speed_upper_mps"
    )
    a2 = z3.Real("delay_other_accel_mps2")
    out: list[Lemma] = []
    un, d = _step(u, a, sigma)
    out.append(Lemma(
        "delay_leader_reachable",
        "any leader action >= -B_L held for sigma in (0, dt], then braking at B_L for any s >= "
        "0, covers at least W(u, sigma + s): the virtual leader braking from a reading stays "
        "behind the real one at every later time (position s = 0, stopping point s large)",
        Obligation("delay_leader_reachable",
                   [u >= 0, a >= -S.bl, s >= 0, sigma > 0, sigma <= S.dt],
                   d + _brake(S, un, s) >= _brake(S, u, sigma + s),
                   {"delay_speed_mps": u, "delay_accel_mps2": a, "delay_horizon_s": s,
                    "delay_sigma_s": sigma}),
    ))
    vn, dv = _step(v, a, sigma)
    vtn, dvt = _step(vt, a, sigma)
    vn2, dv2 = _step(v, a2, sigma)
    out.append(Lemma(
        "delay_ego_monotone",
        "for 0 <= v <= v_up and commands a <= a' (any, >= accel_min), the exact step over any "
        "sigma in (0, dt] ends no faster and no further from (v, a) than from (v_up, a) or "
        "(v, a'): the ego's prediction over the delay from an upper bound of its speed through "
        "its own commands bounds its speed and travel",
        Obligation("delay_ego_monotone",
                   [v >= 0, vt >= v, a >= S.a_min, a2 >= a, sigma > 0, sigma <= S.dt],
                   z3.And(vn <= vtn, dv <= dvt, vn <= vn2, dv <= dv2, dv >= 0),
                   {"delay_ego_speed_mps": v, "delay_ego_speed_upper_mps": vt,
                    "delay_accel_mps2": a, "delay_other_accel_mps2": a2, "delay_sigma_s": sigma}),
    ))
    g, eg, ev, t = z3.Reals("delay_gap_m delay_gap_error_m delay_speed_error_mps delay_age_s")
    u_lo = z3_max(u + ev - b.e_v, 0)  # reading u + ev, less the bound
    u_virtual = z3_max(u_lo - S.bl * t, 0)
    out.append(Lemma(
        "delay_reading_bound",
        "readings off by at most the gap and speed errors: the virtual leader braking from "
        "(reading - e_g, reading - e_v) is behind the real leader braking from its real state "
        "at every time T + s, and after the age T it is the state braking from the reading "
        "reaches (braking T then s is braking T + s)",
        Obligation("delay_reading_bound",
                   [g >= 0, u >= 0, eg >= -b.e_g, eg <= b.e_g, ev >= -b.e_v, ev <= b.e_v,
                    u + ev >= 0, t >= 0, t <= b.t_max, s >= 0],
                   z3.And(
                       g + eg - b.e_g + _brake(S, u_lo, t + s) <= g + _brake(S, u, t + s),
                       _brake(S, u_lo, t) + _brake(S, u_virtual, s) == _brake(S, u_lo, t + s),
                   ),
                   {"delay_gap_m": g, "delay_speed_mps": u, "delay_gap_error_m": eg,
                    "delay_speed_error_mps": ev, "delay_age_s": t, "delay_horizon_s": s}),
    ))
    out.append(_virtual_below_true(S))
    out.extend(_invariance(S, b))
    return out


def _virtual_below_true(S: SymbolicShield) -> Lemma:
    g, v, u, gt, vt, ut, w = z3.Reals(
        "vbt_gap_m vbt_follower_speed_mps vbt_leader_speed_mps vbt_virtual_gap_m "
        "vbt_virtual_follower_speed_mps vbt_virtual_leader_speed_mps vbt_risk_weight"
    )
    premises = [v >= 0, vt >= v, vt <= S.v_max, u >= 0, ut >= 0, g >= gt, gt >= 0, w >= 0, w <= 1,
                g + u * u / (2 * S.bl) >= gt + ut * ut / (2 * S.bl)]
    return Lemma(
        "delay_virtual_below_true",
        "a virtual state whose leader is behind the real one in position and in stopping point "
        "and whose follower is at least as fast has a barrier no larger than the real one",
        Obligation("delay_virtual_below_true", premises,
                   S.barrier(g, v, u, w) >= S.barrier(gt, vt, ut, w),
                   {str(x): x for x in (g, v, u, gt, vt, ut, w)}, risk_weight=w),
    )


def _invariance(S: SymbolicShield, b: _Bounds) -> list[Lemma]:
    """``delay_invariance`` and ``delay_no_collision_within_step`` (module docstring)."""
    names = ("reading_gap_m reading_follower_speed_mps reading_leader_speed_mps "
             "previous_follower_accel_mps2 previous_leader_accel_mps2 follower_accel_mps2 "
             "leader_accel_mps2 gap_error_m follower_speed_error_mps leader_speed_error_mps "
             "risk_weight")
    g0, v0, u0, a0, b0, a, b1, eg, evf, evl, w = z3.Reals(names)
    var = dict(zip(names.split(), (g0, v0, u0, a0, b0, a, b1, eg, evf, evl, w), strict=True))
    dt = S.dt
    # The real state one step after the readings (the previous command held for that step).
    v1, df0 = _step(v0, a0, dt)
    u1, dl0 = _step(u0, b0, dt)
    g1 = g0 + dl0 - df0
    g_r, v_r, u_r = g0 + eg, v0 + evf, u0 + evl
    box = [g0 >= 0, v0 >= 0, v0 <= S.v_max, u0 >= 0, a0 >= S.a_min, a0 <= S.a_max,
           b0 >= -S.bl, b1 >= -S.bl, w >= 0, w <= 1,
           eg >= -b.e_g, eg <= b.e_g, evf >= -b.e_v, evf <= b.e_v, evl >= -b.e_v, evl <= b.e_v,
           g_r >= 0, v_r >= 0, u_r >= 0, v1 <= S.v_max, g1 >= 0,
           S.barrier(g1, v1, u1, w) >= 0]
    if b.steps == 0:  # no delay: the readings are of the current state
        v1, u1, g1 = v0, u0, g0
        box = [*box[:-3], S.barrier(g0, v0, u0, w) >= 0]
    if b.compensate:
        v_up0 = v_r + b.e_v
        vt, dft = _step(v_up0, a0, dt) if b.steps else (v_up0, z3.RealVal(0))
        u_lo = z3_max(u_r - b.e_v, 0)
        horizon = dt if b.steps else z3.RealVal(0)
        gt = g_r - b.e_g + _brake(S, u_lo, horizon) - dft
        ut = z3_max(u_lo - S.bl * horizon, 0)
    else:
        vt, gt, ut = v_r, g_r, u_r
    rows = S.rows_single(z3_max(gt, 0), vt, ut, w)
    command = z3.If(gt < 0, a == rows["a_lo"],
                    z3.And(a >= rows["a_lo"], a <= rows["a_hi"], S.row_single_holds(rows, a)))
    if not b.compensate:
        command = z3.And(gt >= 0, a >= rows["a_lo"], a <= rows["a_hi"],
                         S.row_single_holds(rows, a))
    v2, df1 = _step(v1, a, dt)
    u2, dl1 = _step(u1, b1, dt)
    g2 = g1 + dl1 - df1
    h2 = S.barrier(g2, v2, u2, w)
    derived = {"barrier_m": S.barrier(g1, v1, u1, w), "virtual_gap_m": gt,
               "virtual_follower_speed_mps": vt, "virtual_leader_speed_mps": ut,
               "next_barrier_m": h2, "next_gap_m": g2}
    direct = Obligation("delay_invariance", [*box, command], h2 >= 0, var, derived,
                        violation=h2, risk_weight=w)
    plan = _invariance_plan(S, b, box, (g1, v1, u1), (gt, vt, ut), var) if b.compensate else []
    what = "the compensator's virtual scene" if b.compensate else "the readings taken as exact"
    lemmas = [Lemma(
        "delay_invariance",
        f"readings {b.steps} step(s) old (0 if the bounds have no delay) and off by up to the "
        f"gap and speed errors; rows built on {what}: from a real barrier >= 0, any command the "
        "shield may return (maximum braking where the virtual gap is negative) and any leader "
        "action >= -B_L keep the real barrier >= 0",
        direct, plan,
        "plan: the virtual state is behind the real one (reachability, monotone step, reading "
        "bound); on it the rows give maximum braking or a next virtual barrier >= 0 (chord); "
        "a next virtual barrier >= 0 bounds the real one; maximum braking from the virtual "
        "speed never lowers the real barrier" if plan else "z3 on the statement directly",
        ("delay_leader_reachable", "delay_ego_monotone", "delay_reading_bound",
         "delay_virtual_below_true", "leader_worst_case") if plan else (),
    )]
    lemmas.append(_within_step(S))
    return lemmas


def _invariance_plan(S: SymbolicShield, b: _Bounds, box: list[Any],
                     real: tuple[Term, Term, Term], virtual: tuple[Term, Term, Term],
                     var: dict[str, Term]) -> list[Obligation]:
    """Obligations whose conjunction gives ``delay_invariance`` (its ``method`` says how)."""
    g1, v1, u1 = real
    gt, vt, ut = virtual
    dt, bl2 = S.dt, 2 * S.bl
    # 1. The virtual state is behind the real one (position, position after a braking step,
    #    stopping point) and its ego at least as fast.
    behind = z3.And(g1 >= gt, g1 + _brake(S, u1, dt) >= gt + _brake(S, ut, dt),
                    g1 + u1 * u1 / bl2 >= gt + ut * ut / bl2, v1 <= vt)
    # 2. On the virtual state, the rows give maximum braking or next virtual A, B >= 0.
    vg, vv, vu, va, vw = z3.Reals("dv_gap_m dv_follower_speed_mps dv_leader_speed_mps "
                                  "dv_follower_accel_mps2 dv_risk_weight")
    t = S.rows_single(z3_max(vg, 0), vv, vu, vw)
    vbox = [vv >= 0, vu >= 0, vw >= 0, vw <= 1]
    vn, dfv = _step(vv, va, dt)
    gn = z3_max(vg, 0) + _brake(S, vu, dt) - dfv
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
    rvn, rdf = _step(rv, ra, dt)
    real_next = S.barrier(rg + big_d - rdf, rvn, big_u, rw)
    leader = [big_u >= 0, big_d >= _brake(S, ru, dt),
              big_d + big_u * big_u / bl2 >= ru * ru / bl2]
    rbox = [rv >= 0, xv >= rv, ru >= 0, xu >= 0, rw >= 0, rw <= 1,
            ra >= S.a_min, rg >= xg, rg + _brake(S, ru, dt) >= xg + _brake(S, xu, dt),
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
    lun, ldl = _step(lu, la, dt)
    obligations.append(Obligation(
        "delay_invariance: the real leader's step is no worse than braking at B_L",
        [lu >= 0, la >= -S.bl],
        z3.And(lun >= 0, ldl >= _brake(S, lu, dt), ldl + lun * lun / bl2 >= lu * lu / bl2),
        {str(lu): lu, str(la): la}))
    return obligations


def _next_bound(S: SymbolicShield, rv: Term, xv: Term, ra: Term, xu: Term) -> list[Obligation]:
    """Next virtual A, B >= 0 => next real barrier >= 0: the steps' monotonicity, the virtual
    leader's stopping point, a linear chain on atoms, and the barrier's monotonicity."""
    dt, bl2 = S.dt, 2 * S.bl
    rvn, rdf = _step(rv, ra, dt)
    xvn, xdf = _step(xv, ra, dt)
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
                   [xu >= 0], _brake(S, xu, dt) + xun * xun / bl2 == xu * xu / bl2, names),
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


def _behind_obligations(S: SymbolicShield, b: _Bounds, box: list[Any], behind: Any,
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
    u1, dl0 = _step(u0, b0, dt)
    u_lo = z3_max(u0 + ev - b.e_v, 0)
    ut = z3_max(u_lo - S.bl * dt, 0)
    v1, df0 = _step(v0, a0, dt)
    vt, dft = _step(v0 + evf + b.e_v, a0, dt)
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
                   z3.And(dl0 >= _brake(S, u0, dt),
                          dl0 + _brake(S, u1, dt) >= _brake(S, u0, 2 * dt),
                          dl0 + u1 * u1 / bl2 >= u0 * u0 / bl2), names),
        Obligation("delay_invariance: behind: the reading's lower end and its braking step",
                   [u0 >= 0, ev >= -b.e_v, ev <= b.e_v, u0 + ev >= 0],
                   z3.And(_brake(S, u0, dt) >= _brake(S, u_lo, dt),
                          _brake(S, u0, 2 * dt) >= _brake(S, u_lo, 2 * dt), u0 >= u_lo,
                          _brake(S, u_lo, dt) + _brake(S, ut, dt) == _brake(S, u_lo, 2 * dt),
                          _brake(S, u_lo, dt) + ut * ut / bl2 == u_lo * u_lo / bl2), names),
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


def _within_step(S: SymbolicShield) -> Lemma:
    g, v, u, a, w, sigma = z3.Reals("ws_gap_m ws_follower_speed_mps ws_leader_speed_mps "
                                    "ws_follower_accel_mps2 ws_risk_weight ws_sigma_s")
    vn, df = _step(v, a, S.dt)
    _, dfs = _step(v, a, sigma)
    un, dl = _step(u, -S.bl, S.dt)
    premises = [g >= 0, v >= 0, v <= S.v_max, u >= 0, a >= S.a_min, a <= S.a_max, w >= 0, w <= 1,
                S.barrier(g, v, u, w) >= 0, S.barrier(g + dl - df, vn, un, w) >= 0,
                sigma >= 0, sigma <= S.dt]
    gap = g + _brake(S, u, sigma) - dfs
    return Lemma(
        "delay_no_collision_within_step",
        "a step from a real barrier >= 0 to a real barrier >= 0 (against the leader braking at "
        "B_L, the worst case by delay_leader_reachable) on any command >= accel_min has a "
        "positive gap at every instant of the step",
        Obligation("delay_no_collision_within_step", premises, gap > 0,
                   {str(x): x for x in (g, v, u, a, w, sigma)}, {"gap_at_sigma_m": gap},
                   violation=gap, risk_weight=w),
        requires=("delay_leader_reachable",),
    )


__all__ = ["delay_lemmas"]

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

import z3

from rarl_safe.verify.engine import Lemma, Obligation
from rarl_safe.verify.plans_delay import DelayBounds, invariance_plan, step_for, w_brake
from rarl_safe.verify.symbolic import SymbolicShield, z3_max


def delay_lemmas(S: SymbolicShield) -> list[Lemma]:
    """The lemmas of the module docstring for ``S``'s configuration and sensing bounds."""
    b = DelayBounds(S)
    u, a, s, sigma, v, vt = z3.Reals(
        "delay_speed_mps delay_accel_mps2 delay_horizon_s delay_sigma_s delay_ego_speed_mps "
        "delay_ego_speed_upper_mps"
    )
    a2 = z3.Real("delay_other_accel_mps2")
    out: list[Lemma] = []
    un, d = step_for(u, a, sigma)
    out.append(Lemma(
        "delay_leader_reachable",
        "any leader action >= -B_L held for sigma in (0, dt], then braking at B_L for any s >= "
        "0, covers at least W(u, sigma + s): the virtual leader braking from a reading stays "
        "behind the real one at every later time (position s = 0, stopping point s large)",
        Obligation("delay_leader_reachable",
                   [u >= 0, a >= -S.bl, s >= 0, sigma > 0, sigma <= S.dt],
                   d + w_brake(S, un, s) >= w_brake(S, u, sigma + s),
                   {"delay_speed_mps": u, "delay_accel_mps2": a, "delay_horizon_s": s,
                    "delay_sigma_s": sigma}),
    ))
    vn, dv = step_for(v, a, sigma)
    vtn, dvt = step_for(vt, a, sigma)
    vn2, dv2 = step_for(v, a2, sigma)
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
                       g + eg - b.e_g + w_brake(S, u_lo, t + s) <= g + w_brake(S, u, t + s),
                       w_brake(S, u_lo, t) + w_brake(S, u_virtual, s) == w_brake(S, u_lo, t + s),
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


def _invariance(S: SymbolicShield, b: DelayBounds) -> list[Lemma]:
    """``delay_invariance`` and ``delay_no_collision_within_step`` (module docstring)."""
    names = ("reading_gap_m reading_follower_speed_mps reading_leader_speed_mps "
             "previous_follower_accel_mps2 previous_leader_accel_mps2 follower_accel_mps2 "
             "leader_accel_mps2 gap_error_m follower_speed_error_mps leader_speed_error_mps "
             "risk_weight")
    g0, v0, u0, a0, b0, a, b1, eg, evf, evl, w = z3.Reals(names)
    var = dict(zip(names.split(), (g0, v0, u0, a0, b0, a, b1, eg, evf, evl, w), strict=True))
    dt = S.dt
    # The real state one step after the readings (the previous command held for that step).
    v1, df0 = step_for(v0, a0, dt)
    u1, dl0 = step_for(u0, b0, dt)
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
        vt, dft = step_for(v_up0, a0, dt) if b.steps else (v_up0, z3.RealVal(0))
        u_lo = z3_max(u_r - b.e_v, 0)
        horizon = dt if b.steps else z3.RealVal(0)
        gt = g_r - b.e_g + w_brake(S, u_lo, horizon) - dft
        ut = z3_max(u_lo - S.bl * horizon, 0)
    else:
        vt, gt, ut = v_r, g_r, u_r
    rows = S.rows_single(z3_max(gt, 0), vt, ut, w)
    command = z3.If(gt < 0, a == rows["a_lo"],
                    z3.And(a >= rows["a_lo"], a <= rows["a_hi"], S.row_single_holds(rows, a)))
    if not b.compensate:
        command = z3.And(gt >= 0, a >= rows["a_lo"], a <= rows["a_hi"],
                         S.row_single_holds(rows, a))
    v2, df1 = step_for(v1, a, dt)
    u2, dl1 = step_for(u1, b1, dt)
    g2 = g1 + dl1 - df1
    h2 = S.barrier(g2, v2, u2, w)
    derived = {"barrier_m": S.barrier(g1, v1, u1, w), "virtual_gap_m": gt,
               "virtual_follower_speed_mps": vt, "virtual_leader_speed_mps": ut,
               "next_barrier_m": h2, "next_gap_m": g2}
    direct = Obligation("delay_invariance", [*box, command], h2 >= 0, var, derived,
                        violation=h2, risk_weight=w)
    plan = invariance_plan(S, b, box, (g1, v1, u1), (gt, vt, ut), var) if b.compensate else []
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
    lemmas.append(_withinstep_for(S))
    return lemmas


def _withinstep_for(S: SymbolicShield) -> Lemma:
    g, v, u, a, w, sigma = z3.Reals("ws_gap_m ws_follower_speed_mps ws_leader_speed_mps "
                                    "ws_follower_accel_mps2 ws_risk_weight ws_sigma_s")
    vn, df = step_for(v, a, S.dt)
    _, dfs = step_for(v, a, sigma)
    un, dl = step_for(u, -S.bl, S.dt)
    premises = [g >= 0, v >= 0, v <= S.v_max, u >= 0, a >= S.a_min, a <= S.a_max, w >= 0, w <= 1,
                S.barrier(g, v, u, w) >= 0, S.barrier(g + dl - df, vn, un, w) >= 0,
                sigma >= 0, sigma <= S.dt]
    gap = g + w_brake(S, u, sigma) - dfs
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

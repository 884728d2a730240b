"""Lemmas on collisions, lane changes and conflict zones (see lemmas.py for the box)."""

from __future__ import annotations

import z3

from rarl_safe.verify.engine import Lemma, Obligation
from rarl_safe.verify.plans import Vars, box_of, joint_relation, single_relation
from rarl_safe.verify.symbolic import SymbolicShield, Term, z3_max


def collision_lemmas(S: SymbolicShield) -> list[Lemma]:
    """A non-negative barrier is a positive gap, inside a step too, and the follower can stop."""
    x = Vars()
    hum = box_of(S, x, "human")
    ts = S.rows_single(x.g, x.v, x.u, x.w)
    names = x.named("v", "u", "g", "w")
    out = [
        Lemma(
            "no_collision_positive_gap",
            "h >= 0 => gap > 0 (a non-negative barrier is a positive gap)",
            # No sign assumed on the gap: the statement is used at the next state too.
            Obligation(
                "no_collision_positive_gap",
                [x.v >= 0, x.v <= S.v_max, x.u >= 0, x.w >= 0, x.w <= 1, ts["h"] >= 0],
                x.g > 0,
                names,
                {"barrier_m": ts["h"]},
                violation=x.g,
                risk_weight=x.w,
            ),
        )
    ]
    # Repeated maximum braking from speed v: full steps at -B_F while v >= B_F dt, then a last
    # step at -v_r/dt from the residual speed v_r in [0, B_F dt): distance
    # v^2/(2 B_F) - v_r^2/(2 B_F) + v_r dt / 2. v_r is left free in [0, min(v, B_F dt)]
    # (a superset of its true value), which keeps the statement sound.
    v_r = z3.Real("residual_speed_mps")
    stop_f = x.v * x.v / (2 * S.bf) - v_r * v_r / (2 * S.bf) + v_r * S.dt / 2
    final_gap = x.g + x.u * x.u / (2 * S.bl) - stop_f
    out.append(
        Lemma(
            "no_collision_stop",
            "h >= 0 => a follower braking at a_lo every step stops at least d0 behind a leader "
            "that brakes at B_L to a standstill (discrete stopping distance, last partial step "
            "included)",
            Obligation(
                "no_collision_stop",
                [*hum, ts["h"] >= 0, v_r >= 0, v_r <= x.v, v_r <= S.bf * S.dt],
                z3.And(final_gap >= S.d0(x.w), final_gap > 0),
                {**names, str(v_r): v_r},
                {"barrier_m": ts["h"], "final_gap_m": final_gap},
                violation=final_gap,
                risk_weight=x.w,
            ),
        )
    )
    # Inside a step: positions at time s in [0, dt]; the follower never reaches zero speed
    # early (a >= -v/dt), the leader may stop inside the step and then stays.
    s = z3.Real("time_in_step_s")

    def x_lead(acc: Term, at: Term) -> Term:
        return z3.If(x.u + acc * at < 0, x.u * x.u / (-2 * acc), x.u * at + acc * at * at / 2)

    def x_foll(at: Term) -> Term:
        return x.v * at + x.a * at * at / 2

    gap_s = x.g + x_lead(x.al, s) - x_foll(s)
    acts = [x.a >= ts["a_lo"], x.a <= ts["a_hi"], S.row_single_holds(ts, x.a)]
    in_step = [s >= 0, s <= S.dt]
    closing_s = x_foll(s) - x_lead(-S.bl, s)
    closing_dt = x_foll(S.dt) - x_lead(-S.bl, S.dt)
    sk_g, sk_c, sk_cdt, sk_lead, sk_h, sk_t = z3.Reals(
        "sk_gap sk_closing sk_closing_dt sk_lead_gain sk_next_barrier sk_target"
    )
    names_s = {**x.named("v", "u", "g", "w", "a", "al"), str(s): s}
    v_next = x.v + x.a * S.dt
    plan = [
        Obligation(
            "within_step: leader position at s is no less than braking at B_L",
            [x.u >= 0, x.al >= -S.bl, *in_step],
            x_lead(x.al, s) >= x_lead(-S.bl, s),
            names_s,
        ),
        Obligation(
            "within_step: closing distance at s <= max(0, closing distance at dt)",
            [*hum, x.a >= ts["a_lo"], x.a <= ts["a_hi"], *in_step],
            closing_s <= z3_max(closing_dt, 0),
            names_s,
        ),
        Obligation(
            "within_step: the next speed stays in [0, v_max] (box of the gap lemma)",
            [*hum, x.a >= ts["a_lo"], x.a <= ts["a_hi"]],
            z3.And(v_next >= 0, v_next <= S.v_max),
            names_s,
        ),
        Obligation(
            "within_step: (1 - gamma) h >= 0 and g > 0 on the safe set",
            [*hum, ts["h"] >= 0],
            z3.And(ts["target"] >= 0, x.g > 0),
            names_s,
            risk_weight=x.w,
        ),
        # conservative_row_vehicle gives h(x'_worst) >= (1 - gamma) h; no_collision_positive_gap
        # at the next state turns h(x'_worst) >= 0 into a positive gap g - closing(dt).
        Obligation(
            "within_step: chain",
            [
                sk_h >= sk_t,
                sk_t >= 0,
                z3.Implies(sk_h >= 0, sk_g - sk_cdt > 0),
                sk_g > 0,
                sk_lead >= 0,
                sk_c <= z3_max(sk_cdt, 0),
            ],
            sk_g + sk_lead - sk_c > 0,
            {},
        ),
    ]
    out.append(
        Lemma(
            "no_collision_within_step",
            "h >= 0, any command the QP may return, any leader action >= -B_L => the gap stays "
            "positive at every instant of the step, not only at its end",
            Obligation(
                "no_collision_within_step",
                [*hum, ts["h"] >= 0, *acts, x.al >= -S.bl, *in_step],
                gap_s > 0,
                names_s,
                {"gap_at_time_m": gap_s},
                violation=gap_s,
            ),
            plan,
            "plan: gap(s) = g + x_L(s) - x_F(s) >= g - closing(s) (leader no worse than braking at "
            "B_L), closing(s) <= max(0, closing(dt)) (follower-minus-worst-leader distance is "
            "convex until the leader stops and grows after), g > 0, and g - closing(dt) > 0 by "
            "conservative_row_vehicle and no_collision_positive_gap at the next state",
            ("conservative_row_vehicle", "no_collision_positive_gap"),
        )
    )
    return out


def lane_change_lemmas(S: SymbolicShield) -> list[Lemma]:
    """An admitted change starts both new relations inside their safe sets (so the one-step
    lemmas apply to them), and a human target-lane follower keeps a positive gap braking at
    its comfortable deceleration."""
    x = Vars("lc_")
    hum = box_of(S, x, "human")
    # admit_lane_changes samples the manoeuvre from t = 0 (x_ego(0) = 0, v_ego(0) = v): its
    # first leader sample is the barrier now (tests/verify checks the profile starts there).
    admit = S.barrier(x.g + x.u * 0 - 0, x.v, x.u, x.w) >= 0
    direct, plan = single_relation(S, x, x.u, "lane_change_leader", admit, hum, stationary=False)
    out = [
        Lemma(
            "lane_change_leader",
            "an admitted change (leader barrier >= 0 at the start of the manoeuvre) gives a new "
            "relation ego -> target leader on which the fallback is feasible and h stays >= 0",
            direct,
            plan,
            "plan: as invariance_vehicle, from the admission condition",
            ("leader_worst_case",),
        )
    ]
    # A stationary obstacle on the target lane (its end, a red light): admission samples
    # barrier(obstacle_gap - x_ego(t), v_ego(t), 0) from t = 0, and the change adds the
    # relation (ego, obstacle) with that gap.
    o = Vars("lco_")
    admit_obstacle = S.barrier(o.g - 0, o.v, z3.RealVal(0), o.w) >= 0
    direct, plan = single_relation(
        S,
        o,
        z3.RealVal(0),
        "lane_change_obstacle",
        admit_obstacle,
        box_of(S, o, "obstacle"),
        stationary=True,
    )
    out.append(
        Lemma(
            "lane_change_obstacle",
            "an admitted change onto a lane with a stationary obstacle (its barrier >= 0 at the "
            "start of the manoeuvre) gives a relation ego -> obstacle on which the fallback is "
            "feasible and h stays >= 0",
            direct,
            plan,
            "plan: as invariance_obstacle, from the admission condition",
        )
    )
    y = Vars("lcf_")  # follower = controlled target-lane follower, leader = the ego
    ctl = box_of(S, y, "controlled")
    own = S.barrier(y.g, y.v, y.u, y.w) >= 0  # its own barrier behind the ego, its own risk
    direct, plan = joint_relation(S, y, "lane_change_follower_controlled", own, ctl, "invariance")
    out.append(
        Lemma(
            "lane_change_follower_controlled",
            "an admitted change with a controlled target-lane follower (own barrier >= 0 behind "
            "the ego) gives a joint relation on which the fallback is feasible and h stays >= 0",
            direct,
            plan,
            "plan: as invariance_joint, from the admission condition",
        )
    )
    # Human follower: speed v_f >= 0, ego speed v_e in [0, v_max], gap g, ego risk w. Worst
    # case: the ego brakes at b_c(r) to a standstill (braking no harder than that is the
    # assumption), the follower keeps its speed for tau(r), then brakes at b_c(r).
    v_f, v_e, g, w, s = z3.Reals("follower_speed_mps ego_speed_mps gap_m risk_weight time_s")
    bc, tau, d0 = S.comfort(w), S.tau(w), S.d0(w)
    need = S.d_safe(v_f, v_e, w, bf=bc, bl=bc)
    x_e = z3.If(s * bc <= v_e, v_e * s - bc * s * s / 2, v_e * v_e / (2 * bc))
    late = s - tau
    x_f = z3.If(
        s <= tau,
        v_f * s,
        z3.If(late * bc <= v_f, v_f * s - bc * late * late / 2, v_f * tau + v_f * v_f / (2 * bc)),
    )
    gap_s = g + x_e - x_f
    box = [v_f >= 0, v_e >= 0, v_e <= S.v_max, g >= 0, w >= 0, w <= 1, s >= 0]
    out.append(
        Lemma(
            "lane_change_follower_human",
            "an admitted change with a human target-lane follower (gap >= d_safe with both braking "
            "at b_c(r)) => if the ego brakes no harder than b_c(r) and the follower reacts within "
            "tau(r) braking at b_c(r), the gap stays >= d0(r) > 0 at every time",
            Obligation(
                "lane_change_follower_human",
                [*box, g - need >= 0],
                z3.And(gap_s >= d0, gap_s > 0),
                {str(v): v for v in (v_f, v_e, g, w, s)},
                {"gap_at_time_m": gap_s},
                violation=gap_s,
                risk_weight=w,
            ),
            method="z3 on the statement, with the ego braking at exactly b_c(r) to a standstill: "
            "an ego braking no harder is at every time at least as far ahead (position grows "
            "with acceleration), an argument made here, not by z3",
        )
    )
    return out


def comfort_lemmas(S: SymbolicShield) -> list[Lemma]:
    """The comfort bound (rarl_safe.shield.comfort) keeps a human follower's comfort barrier.

    After an admitted change the ego leads a human follower; the shield bounds the ego's
    braking from below so that h_c (d_safe with both vehicles at b_c(r), the ego's risk)
    keeps h_c(x') >= (1 - gamma) h_c(x) when the follower brakes at b_c(r).
    """
    v, u, g, w, a, a2 = z3.Reals(
        "human_follower_speed_mps ego_speed_mps gap_m risk_weight "
        "ego_accel_mps2 other_ego_accel_mps2"
    )
    box = [v >= 0, u >= 0, u <= S.v_max, g >= 0, w >= 0, w <= 1]
    interval = [a >= S.a_lo(u), a <= S.a_hi(u)]
    h_c = g - S.d_safe(v, u, w, bf=S.comfort(w), bl=S.comfort(w))
    target = (1 - S.gamma(w)) * h_c
    a_rec = S.comfort_recovery_accel(u, w)
    hn, gap_next = S.comfort_next(g, v, u, a, w)
    hn_rec, _ = S.comfort_next(g, v, u, a_rec, w)
    hn_2, _ = S.comfort_next(g, v, u, a2, w)
    names = {str(x): x for x in (v, u, g, w, a)}
    big_g, big_v, big_u = z3.Reals(
        "comfort_any_gap_m comfort_any_follower_speed_mps comfort_any_ego_speed_mps"
    )
    direct = Obligation(
        "lane_change_comfort",
        [*box, h_c >= 0, *interval, hn >= target],
        z3.And(hn_rec >= target, hn >= 0, gap_next >= S.d0(w), gap_next > 0),
        names,
        {"comfort_barrier_m": h_c, "next_comfort_barrier_m": hn},
        violation=hn,
        risk_weight=w,
    )
    plan = [
        Obligation(
            "comfort: braking at comfort (a_rec) meets the bound's condition",
            [*box, h_c >= 0],
            hn_rec >= target,
            names,
            risk_weight=w,
        ),
        Obligation(
            "comfort: h_c(x') increases with the ego's command (so every command above "
            "the bound meets it)",
            [*box, *interval, a2 >= a, a2 <= S.a_hi(u)],
            hn_2 >= hn,
            {**names, str(a2): a2},
            risk_weight=w,
        ),
        Obligation(
            "comfort: (1 - gamma) h_c >= 0 on the comfort safe set",
            [*box, h_c >= 0],
            target >= 0,
            names,
            risk_weight=w,
        ),
        Obligation(
            "comfort: both next speeds are >= 0",
            [*box, *interval],
            z3.And(v + z3_max(-S.comfort(w), -v / S.dt) * S.dt >= 0, u + a * S.dt >= 0),
            names,
            risk_weight=w,
        ),
        # h_c(x') is the comfort barrier of the next state (gap', v', u'); for every state
        # with speeds >= 0 a non-negative comfort barrier is a gap >= d0 > 0.
        Obligation(
            "comfort: h_c >= 0 => gap >= d0 > 0 (any state, so the next one too)",
            [
                big_v >= 0,
                big_u >= 0,
                w >= 0,
                w <= 1,
                big_g - S.d_safe(big_v, big_u, w, bf=S.comfort(w), bl=S.comfort(w)) >= 0,
            ],
            z3.And(big_g >= S.d0(w), big_g > 0),
            {str(w): w},
            risk_weight=w,
        ),
    ]
    return [
        Lemma(
            "lane_change_comfort",
            "a human target-lane follower braking at b_c(r) after an admitted change: from h_c >= "
            "0, the ego braking at comfort satisfies the comfort bound's condition, every command "
            "above the bound keeps h_c >= 0, and the gap stays >= d0 > 0",
            direct,
            plan,
            "plan: feasibility at a_rec, monotonicity in the ego's command, decay and positive gap",
        )
    ]


def conflict_lemmas(S: SymbolicShield) -> list[Lemma]:
    """A yielding vehicle keeps its stationary obstacle at the zone entry."""
    x = Vars("cz_")
    entry = z3.Real("cz_entry_m")
    box = [x.v >= 0, x.v <= S.v_max, x.w >= 0, x.w <= 1, x.g == z3_max(entry, 0)]
    t = S.rows_single(x.g, x.v, z3.RealVal(0), x.w)
    direct, plan = single_relation(
        S, x, z3.RealVal(0), "conflict_zone", t["h"] >= 0, box, stationary=True
    )
    _, df = S.step(x.v, x.a)
    direct.goal = z3.And(direct.goal, entry - df >= S.d0(x.w), entry - df > 0)
    direct.variables[str(entry)] = entry
    direct.derived["next_entry_m"] = entry - df
    # The entry is ahead (so the obstacle's gap is the entry distance and the next gap is
    # entry - travel), and at any state a non-negative obstacle barrier is a gap >= d0 > 0;
    # with h(x') >= 0 from the invariance obligations, the next entry distance is >= d0.
    any_gap, any_speed = z3.Reals("cz_any_gap_m cz_any_speed_mps")
    plan += [
        Obligation(
            "conflict_zone: the entry is ahead (entry > 0)",
            [*box, t["h"] >= 0],
            entry > 0,
            direct.variables,
            risk_weight=x.w,
        ),
        Obligation(
            "conflict_zone: h >= 0 => gap >= d0 > 0 at any state (so at the next one)",
            [any_speed >= 0, x.w >= 0, x.w <= 1, S.barrier(any_gap, any_speed, 0, x.w) >= 0],
            z3.And(any_gap >= S.d0(x.w), any_gap > 0),
            {str(x.w): x.w},
            risk_weight=x.w,
        ),
    ]
    out = [
        Lemma(
            "conflict_zone",
            "a vehicle that must yield gets a stationary obstacle at the entry (gap max(entry, "
            "0)); from h >= 0 there, any command the QP may return keeps h >= 0 and the front at "
            "least d0 > 0 before the entry",
            direct,
            plan,
            "plan: as invariance_obstacle, plus the entry distance",
        )
    ]
    # Advisory: conflict.yield_obstacles calls a vehicle committed when
    # entry < v^2/(2 B_F) + B_F dt^2/8: the continuous-time braking distance plus the most
    # the discrete last partial step (v_r dt / 2 >= v_r^2/(2 B_F)) can add. Checked for
    # v < B_F dt, where the vehicle stops in one step.
    v, e = z3.Reals("cz_speed_mps cz_entry_m")
    not_committed = z3.And(e > 0, e >= v * v / (2 * S.bf) + S.bf * S.dt * S.dt / 8)
    out.append(
        Lemma(
            "conflict_yield_stoppable",
            "a vehicle slower than B_F dt that yield_obstacles calls not committed "
            "(entry >= v^2/(2 B_F) + B_F dt^2/8) stops at or before the entry under maximum "
            "braking",
            Obligation(
                "conflict_yield_stoppable",
                [v >= 0, v < S.bf * S.dt, not_committed],
                v * S.dt / 2 <= e,
                {str(v): v, str(e): e},
                {"stopping_distance_m": v * S.dt / 2},
                violation=e - v * S.dt / 2,
            ),
            advisory=True,
        )
    )
    return out

"""The z3 terms of rarl_safe.verify.symbolic against the shield's own numpy code.

If the shield's barrier, actuation interval, kinematics, rows, schedule or lane-change
profile change, these comparisons fail, so the proofs cannot silently drift from the code.
"""

from __future__ import annotations

import numpy as np
import pytest
import z3

from rarl_safe.shield import ConflictRelations, RiskSchedule, Scene, ShieldConfig
from rarl_safe.shield import barrier as bar
from rarl_safe.shield.conflict import yield_obstacles
from rarl_safe.shield.lane_change import _ego_profile
from rarl_safe.verify.symbolic import SymbolicShield, schedule_line, value
from tests.verify.conftest import fast_decay_config, zero_gap_config

CONFIGS = [
    ShieldConfig(),
    ShieldConfig(
        dt_s=0.05,
        accel_min_mps2=-8.0,
        accel_max_mps2=3.0,
        speed_max_mps=30.0,
        leader_brake_mps2=9.0,
        risk=RiskSchedule(shape=2.0),
    ),
    zero_gap_config(),
    fast_decay_config(),
]
v, u, g, w, a = z3.Reals("v u g w a")


def _points(rng: np.random.Generator, cfg: ShieldConfig, n: int = 12) -> list[dict[str, float]]:
    out = []
    for _ in range(n):
        vv = float(rng.choice([0.0, rng.uniform(0, 0.7), rng.uniform(0, cfg.speed_max_mps)]))
        uu = float(rng.choice([0.0, rng.uniform(0, 0.9), rng.uniform(0, cfg.speed_max_mps)]))
        r = float(rng.choice([0.0, 1.0, rng.uniform()]))
        need = float(bar.required_gap_m(vv, uu, r, cfg))
        out.append({"v": vv, "u": uu, "r": r, "g": max(0.0, need + rng.normal(0.0, 3.0))})
    return out


def _subs(p: dict[str, float], sym: SymbolicShield, **extra: float) -> dict[z3.ArithRef, float]:
    return {
        v: p["v"],
        u: p["u"],
        g: p["g"],
        w: p["r"] ** sym.shape,
        **{z3.Real(k): x for k, x in extra.items()},
    }


@pytest.mark.parametrize("cfg", CONFIGS, ids=["default", "other", "zero_gap", "fast_decay"])
def test_barrier_interval_step_match_the_shield(cfg: ShieldConfig) -> None:
    sym = SymbolicShield(cfg)
    rng = np.random.default_rng(1)
    for p in _points(rng, cfg):
        s = _subs(p, sym)
        assert value(sym.d_safe(v, u, w), s) == pytest.approx(
            float(bar.required_gap_m(p["v"], p["u"], p["r"], cfg)), abs=1e-9
        )
        assert value(sym.barrier(g, v, u, w), s) == pytest.approx(
            float(bar.barrier_m(p["g"], p["v"], p["u"], p["r"], cfg)), abs=1e-9
        )
        lo, hi = bar.actuation_interval(np.array([p["v"]]), cfg)
        assert value(sym.a_lo(v), s) == pytest.approx(float(lo[0]), abs=1e-12)
        assert value(sym.a_hi(v), s) == pytest.approx(float(hi[0]), abs=1e-9)
        for acc in (float(lo[0]), float(hi[0]), -cfg.leader_brake, 1.0):
            s_a = {**s, a: acc}
            speed, dist = bar.step_exact(p["v"], acc, cfg.dt_s)
            sym_speed, sym_dist = sym.step(v, a)
            assert value(sym_speed, s_a) == pytest.approx(float(speed), abs=1e-9)
            assert value(sym_dist, s_a) == pytest.approx(float(dist), abs=1e-9)


@pytest.mark.parametrize("cfg", CONFIGS, ids=["default", "other", "zero_gap", "fast_decay"])
def test_rows_match_build_rows(cfg: ShieldConfig) -> None:
    """Single rows (human leader, obstacle) and joint rows, safe and recovering."""
    sym = SymbolicShield(cfg)
    rng = np.random.default_rng(2)
    for p in _points(rng, cfg):
        s = _subs(p, sym)
        speed = np.array([p["u"], p["v"]])
        lo, hi = bar.actuation_interval(speed, cfg)
        risk = np.array([0.3, p["r"]])
        for leader, controlled in ((0, [False, True]), (-1, [False, True]), (0, [True, True])):
            scene = Scene(speed, controlled, [[1, leader]], [p["g"]])
            joint = bar.joint_relations(scene)
            rows = bar.build_rows(scene, risk, lo, hi, joint, cfg).rows
            if joint[0]:
                t = sym.rows_joint(g, v, u, w)
                want_kappa = [
                    value(t["beta_a"] / t["alpha_a"], s),
                    value(t["beta_b"] / t["alpha_b"], s),
                ]
                want_bound = [
                    value((t["ca"] - t["rhs_a"]) / t["alpha_a"], s),
                    value((t["cb"] - t["rhs_b"]) / t["alpha_b"], s),
                ]
                np.testing.assert_allclose(rows.kappa, want_kappa, rtol=1e-9, atol=1e-9)
                np.testing.assert_allclose(rows.bound, want_bound, rtol=1e-9, atol=1e-7)
            else:
                uu = u if leader >= 0 else z3.RealVal(0)
                t = sym.rows_single(g, v, uu, w)
                assert rows.bound[0] == pytest.approx(value(t["bound"], s), rel=1e-9, abs=1e-7)
                assert rows.kappa[0] == 0.0
            assert float(
                bar.barrier_m(p["g"], p["v"], p["u"] if leader >= 0 else 0.0, p["r"], cfg)
            ) == pytest.approx(value(t["h"], s), abs=1e-9)


def test_schedule_is_read_from_the_schedule_functions() -> None:
    sched = RiskSchedule(standstill_gap_m=(1.0, 4.0), shape=3.0)
    line = schedule_line(sched.standstill_gap, 3.0, "standstill_gap")
    assert (line.low, line.high) == (1.0, 4.0)
    with pytest.raises(ValueError, match="not low"):
        schedule_line(lambda r: 1.0 + 3.0 * np.sqrt(r), 1.0, "standstill_gap")


def test_lane_change_profile_starts_now_and_comfort_gap_matches() -> None:
    """lane_change_leader assumes the admission samples t = 0 with x = 0 and v = v0;
    lane_change_follower_human uses required_gap_m with both brakings at b_c(r)."""
    cfg = ShieldConfig()
    sym = SymbolicShield(cfg)
    for v0, acc in ((0.0, 1.0), (12.0, -3.0), (39.5, 2.5)):
        t, speeds, dist = _ego_profile(v0, acc, cfg)
        assert (t[0], dist[0], speeds[0]) == (0.0, 0.0, v0)
    for vf, ve, r in ((10.0, 20.0, 0.0), (30.0, 5.0, 0.7), (0.0, 0.0, 1.0)):
        bc = float(cfg.risk.comfort_brake(r))
        want = float(
            bar.required_gap_m(vf, ve, r, cfg, follower_brake_mps2=bc, leader_brake_mps2=bc)
        )
        term = sym.d_safe(v, u, w, bf=sym.comfort(w), bl=sym.comfort(w))
        assert value(term, {v: vf, u: ve, w: r}) == pytest.approx(want, abs=1e-9)


def test_committed_threshold_of_the_advisory_lemma_is_the_code_s() -> None:
    """conflict_yield_stoppable reads 'not committed' as entry >= v^2/(2 B_F) + B_F dt^2/8."""
    cfg = ShieldConfig()
    speed = 0.5
    threshold = speed**2 / (2.0 * cfg.brake_mps2) + cfg.brake_mps2 * cfg.dt_s**2 / 8.0
    for entry, stops in ((threshold * 1.01, True), (threshold * 0.99, False)):
        # Vehicle 0 (controlled, no priority) against vehicle 1 (human, priority, close).
        conflicts = ConflictRelations([[0, 1]], [[entry, 1.0]], [[entry + 5.0, 6.0]], [1])
        stop, _, _ = yield_obstacles(
            conflicts, np.array([speed, 10.0]), np.array([True, False]), np.zeros(2), cfg
        )
        assert bool(stop[0, 0]) is stops


def test_comfort_terms_match_the_comfort_bound_code() -> None:
    """lane_change_comfort's h_c(x') is comfort.comfort_next_barrier_m, and the shield's
    comfort bound is the smallest command meeting h_c(x') >= (1 - gamma) h_c (or a_lo)."""
    from rarl_safe.shield.comfort import comfort_barrier_m, comfort_bounds, comfort_next_barrier_m

    cfg = ShieldConfig()
    sym = SymbolicShield(cfg)
    rng = np.random.default_rng(3)
    acc = z3.Real("acc")
    for _ in range(12):
        vf, ve, r = rng.uniform(0, 35), rng.uniform(0, 40), float(rng.choice([0.0, rng.uniform()]))
        need = -float(comfort_barrier_m(0.0, vf, ve, r, cfg))
        gap = max(0.0, need + rng.normal(2.0, 3.0))
        lo, hi = bar.actuation_interval(np.array([ve]), cfg)
        a_e = float(rng.uniform(lo[0], hi[0]))
        term, _ = sym.comfort_next(g, v, u, acc, w)
        got = value(term, {g: gap, v: vf, u: ve, acc: a_e, w: r})
        assert got == pytest.approx(
            float(comfort_next_barrier_m(gap, vf, ve, a_e, r, cfg)), abs=1e-9
        )
        scene = Scene([vf, ve], [False, True], [[0, 1]], [gap], comfort=[True])
        both_lo, both_hi = bar.actuation_interval(np.array([vf, ve]), cfg)
        bounds = comfort_bounds(scene, np.array([0.0, r]), both_lo, both_hi, cfg)
        assert bounds is not None
        bound = float(bounds.bound_mps2[0])
        h = float(comfort_barrier_m(gap, vf, ve, r, cfg))
        if h >= 0.0:
            a_rec = value(sym.comfort_recovery_accel(u, w), {u: ve, w: r})
            assert bound <= a_rec + 1e-9  # lane_change_comfort: braking at comfort suffices
            if bound > float(lo[0]) + 1e-9:
                target = (1.0 - float(cfg.risk.decay(r))) * h
                at_bound = float(comfort_next_barrier_m(gap, vf, ve, bound, r, cfg))
                assert at_bound == pytest.approx(target, abs=1e-6)


def test_configs_the_model_cannot_describe_are_refused() -> None:
    from rarl_safe.verify.unchecked import unchecked_config

    with pytest.raises(ValueError, match="B_F"):
        SymbolicShield(unchecked_config(accel_min_mps2=0.0))
    with pytest.raises(ValueError, match="comfort_brake_mps2"):
        SymbolicShield(unchecked_config(risk={"comfort_brake_mps2": (3.5, 0.0)}))

"""Sampling falsification with hypothesis: states where the real Shield's output leaves the
safe set. Nothing for a PROVED configuration; the counterexample for an unsafe one."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import HealthCheck, find, given, settings
from hypothesis import strategies as st

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import barrier_m, required_gap_m, step_exact
from tests.verify.conftest import fast_decay_config, zero_gap_config

#: Float rounding of the shield's numpy code and its row check tolerance (1e-7 m/s^2 times a
#: row coefficient of at most a few dt^2) stay far below this [m].
TOL_M = 1e-6
SETTINGS = settings(
    max_examples=300,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)


@st.composite
def situations(draw: Any) -> dict[str, Any]:
    """A relation inside the safe set, a proposal and the leader's action."""
    return {
        "kind": draw(st.sampled_from(["human", "obstacle", "controlled"])),
        "v": draw(st.one_of(st.just(0.0), st.floats(0.0, 1.0), st.floats(0.0, 40.0))),
        "u": draw(st.one_of(st.just(0.0), st.floats(0.0, 1.0), st.floats(0.0, 40.0))),
        "risk": draw(st.one_of(st.just(0.0), st.just(1.0), st.floats(0.0, 1.0))),
        "slack": draw(st.one_of(st.just(0.0), st.floats(0.0, 0.1), st.floats(0.0, 30.0))),
        "proposal": draw(st.floats(-8.0, 5.0)),
        "lead_proposal": draw(st.floats(-8.0, 5.0)),
        "lead_accel": draw(st.one_of(st.just(-1e9), st.floats(-1.0, 4.0))),  # -1e9: at -B_L
    }


def outcome(s: dict[str, Any], cfg: ShieldConfig) -> dict[str, float]:
    """One step of the real Shield from situation ``s``: barrier and gap before and after."""
    kind, v, risk = s["kind"], s["v"], s["risk"]
    u = 0.0 if kind == "obstacle" else s["u"]
    gap = float(required_gap_m(v, u, risk, cfg)) + s["slack"]
    shield = Shield(cfg)
    if kind == "obstacle":
        out = shield.filter(
            Scene([v], [True], [[0, -1]], [gap]), accel_mps2=[s["proposal"]], risk=[risk]
        )
        a_f, a_l = float(out.accel_mps2[0]), 0.0
    else:
        out = shield.filter(
            Scene([u, v], [kind == "controlled", True], [[1, 0]], [gap]),
            accel_mps2=[s["lead_proposal"], s["proposal"]],
            risk=[0.0, risk],
        )
        a_f = float(out.accel_mps2[1])
        a_l = (
            float(out.accel_mps2[0])
            if kind == "controlled"
            else max(-cfg.leader_brake, s["lead_accel"])
        )
    (v_next, u_next), (d_f, d_l) = step_exact(np.array([v, u]), np.array([a_f, a_l]), cfg.dt_s)
    gap_next = gap + (0.0 if kind == "obstacle" else float(d_l)) - float(d_f)
    u_next = 0.0 if kind == "obstacle" else float(u_next)
    return {
        "barrier_m": float(out.barrier_m[0]),
        "gap_m": gap,
        "next_gap_m": gap_next,
        "next_barrier_m": float(barrier_m(gap_next, float(v_next), u_next, risk, cfg)),
    }


def broken(s: dict[str, Any], cfg: ShieldConfig) -> bool:
    """The shield's own barrier says safe, yet the gap is not positive or the step leaves the
    safe set."""
    o = outcome(s, cfg)
    return o["barrier_m"] >= 0.0 and (
        o["gap_m"] <= 0.0 or o["next_gap_m"] <= 0.0 or o["next_barrier_m"] < -TOL_M
    )


@SETTINGS
@given(situations())
def test_nothing_found_for_the_proved_default_config(s: dict[str, Any]) -> None:
    assert not broken(s, ShieldConfig()), outcome(s, ShieldConfig())


def test_finds_the_counterexample_of_a_decay_rate_above_one() -> None:
    cfg = fast_decay_config()
    s = find(situations(), lambda s: broken(s, cfg), settings=SETTINGS)
    o = outcome(s, cfg)
    assert o["barrier_m"] >= 0.0 and o["next_barrier_m"] < 0.0


def test_finds_the_counterexample_of_a_zero_standstill_gap() -> None:
    cfg = zero_gap_config()
    s = find(situations(), lambda s: broken(s, cfg), settings=SETTINGS)
    o = outcome(s, cfg)
    assert o["barrier_m"] >= 0.0 and min(o["gap_m"], o["next_gap_m"]) <= 0.0

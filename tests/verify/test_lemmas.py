"""The lemmas: PROVED for the default configuration, REFUTED (with a counterexample the real
Shield replays) for configurations that are unsafe on purpose, never UNKNOWN-as-PROVED."""

from __future__ import annotations

import math

import pytest

from rarl_safe.shield import ShieldConfig
from rarl_safe.verify.engine import PROVED, REFUTED, UNKNOWN
from rarl_safe.verify.replay import replay
from rarl_safe.verify.run import VerifyReport, build_lemmas, verify_config
from tests.verify.conftest import TEST_TIMEOUT_S, fast_decay_config, zero_gap_config

GUARANTEES = {
    "fallback_feasible_vehicle",
    "fallback_feasible_obstacle",
    "fallback_feasible_joint",
    "invariance_vehicle",
    "invariance_obstacle",
    "invariance_joint",
    "conservative_row_vehicle",
    "conservative_row_joint",
    "no_collision_positive_gap",
    "no_collision_stop",
    "no_collision_within_step",
    "lane_change_leader",
    "lane_change_obstacle",
    "lane_change_follower_controlled",
    "lane_change_follower_human",
    "lane_change_comfort",
    "conflict_zone",
    "rows_well_posed",
    "leader_worst_case",
    "recovery_fallback_feasible",
}


def test_default_config_every_guarantee_proved(default_report: VerifyReport) -> None:
    names = {r.name for r in default_report.lemmas}
    assert names >= GUARANTEES
    for r in default_report.lemmas:
        assert r.result == PROVED, (r.name, r.reason)
        assert r.counterexample is None and r.seconds >= 0.0
    assert default_report.proved and default_report.complete
    data = default_report.to_dict()
    for entry in data["lemmas"]:
        assert {"name", "result", "counterexample", "seconds"} <= set(entry)
    assert data["assumptions"] and data["parameter_box"]["risk"] == [0.0, 1.0]


def test_advisory_conflict_finding_is_proved_and_holds_numerically(
    default_report: VerifyReport,
) -> None:
    """conflict_yield_stoppable (outside the verdict) is PROVED since the committed test uses
    the discrete braking distance bound v^2/(2 B_F) + B_F dt^2/8; with the continuous distance
    alone, z3 had refuted it (0.5 m/s, entry 0.0234 m: one braking step travels 0.025 m).
    Replayed here with the real kinematics: at the threshold the vehicle stops in time, and
    the old threshold really was overrun."""
    import numpy as np

    from rarl_safe.shield.barrier import actuation_interval, step_exact

    assert "conflict_yield_stoppable" not in {r.name for r in default_report.lemmas}
    (res,) = [r for r in default_report.findings if r.name == "conflict_yield_stoppable"]
    assert res.advisory and res.result == PROVED
    cfg = ShieldConfig()
    bf, dt = cfg.brake_mps2, cfg.dt_s
    speeds = np.linspace(0.0, bf * dt, 41, endpoint=False)[1:]
    lo, _ = actuation_interval(speeds, cfg)
    overrun_old = 0
    for speed, a_lo in zip(speeds, lo, strict=True):
        _, dist = step_exact(float(speed), float(a_lo), dt)
        assert float(dist) <= speed**2 / (2 * bf) + bf * dt**2 / 8 + 1e-12
        overrun_old += float(dist) > speed**2 / (2 * bf)
    assert overrun_old > 0


@pytest.mark.parametrize("lemma", ["no_collision_positive_gap", "no_collision_stop"])
def test_zero_standstill_gap_is_refuted_and_replays(lemma: str) -> None:
    cfg = zero_gap_config()
    report = verify_config(cfg, TEST_TIMEOUT_S, only=(lemma,))
    (res,) = [r for r in report.lemmas if r.name == lemma]
    assert res.result == REFUTED and res.counterexample is not None
    assert res.counterexample["gap_m"] <= 0.0 <= res.counterexample["barrier_m"]
    if lemma == "no_collision_positive_gap":
        shown = replay(lemma, res.counterexample, cfg)
        assert shown["violation"] is not None, shown
        assert shown["barrier_m"] >= 0.0 and res.counterexample["gap_m"] <= 0.0


@pytest.mark.parametrize("lemma", ["invariance_vehicle", "invariance_obstacle"])
def test_decay_rate_above_one_is_refuted_and_replays(lemma: str) -> None:
    cfg = fast_decay_config()
    report = verify_config(cfg, TEST_TIMEOUT_S, only=(lemma,))
    (res,) = [r for r in report.lemmas if r.name == lemma]
    assert res.result == REFUTED and res.counterexample is not None
    shown = replay(lemma, res.counterexample, cfg)
    # The real Shield returns a command and the real kinematics leave the safe set.
    assert shown["barrier_m"] >= 0.0 > shown["next_barrier_m"], shown
    assert shown["violation"] is not None
    # The proof obligations that do not depend on the decay rate still hold.
    ok = verify_config(cfg, TEST_TIMEOUT_S, only=("fallback_feasible_vehicle",))
    assert ok.lemmas[0].result == PROVED


def test_unknown_is_never_reported_as_proved() -> None:
    """With a time budget far too small, the hard lemmas come back UNKNOWN, not PROVED."""
    _, lemmas = build_lemmas(ShieldConfig())
    from rarl_safe.verify.engine import run_lemma

    hard = [lem for lem in lemmas if lem.name == "invariance_joint"]
    for lemma in hard:
        res = run_lemma(lemma, timeout_s=0.002)
        assert res.result in (UNKNOWN, PROVED)
        if res.result == PROVED:  # only if z3 really answered unsat for every obligation
            assert all(ob["result"] == PROVED for ob in res.obligations) or not lemma.plan
        assert res.result != REFUTED


def test_requirement_not_proved_downgrades_the_lemma() -> None:
    from rarl_safe.verify.engine import LemmaResult, resolve_requirements

    _, lemmas = build_lemmas(ShieldConfig())
    chosen = [lem for lem in lemmas if lem.name in ("leader_worst_case", "invariance_vehicle")]
    results = [
        LemmaResult("leader_worst_case", UNKNOWN, None, 0.0, "", "", "timeout"),
        LemmaResult("invariance_vehicle", PROVED, None, 0.0, "", ""),
    ]
    resolve_requirements(results, chosen)
    assert results[1].result == UNKNOWN and "leader_worst_case" in results[1].reason


def test_counterexample_risk_is_reported() -> None:
    report = verify_config(fast_decay_config(), TEST_TIMEOUT_S, only=("invariance_obstacle",))
    cex = report.lemmas[-1].counterexample
    assert cex is not None and math.isfinite(cex["risk"]) and 0.0 <= cex["risk"] <= 1.0


def test_solver_that_never_decides_gives_unknown(monkeypatch: pytest.MonkeyPatch) -> None:
    """Whatever the plan, splits and requirements: no unsat answer, no PROVED."""
    import z3

    from rarl_safe.verify import engine

    class Undecided:
        def reason_unknown(self) -> str:
            return "canned: undecided"

    monkeypatch.setattr(engine, "_check", lambda constraints, timeout_s: (z3.unknown, Undecided()))
    _, lemmas = build_lemmas(ShieldConfig())
    for lemma in lemmas:
        res = engine.run_lemma(lemma, timeout_s=1.0)
        assert res.result == UNKNOWN, lemma.name
        assert "undecided" in res.reason and res.counterexample is None


def test_vacuous_statement_is_not_proved() -> None:
    import z3

    from rarl_safe.verify.engine import Lemma, Obligation, run_lemma

    x = z3.Real("x")
    lemma = Lemma(
        "vacuous", "x > 1 and x < 0 => anything", Obligation("v", [x > 1, x < 0], x == 5, {"x": x})
    )
    res = run_lemma(lemma, 5.0)
    assert res.result == UNKNOWN and "vacuous" in res.reason

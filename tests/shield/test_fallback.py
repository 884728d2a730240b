"""When the QP cannot be trusted, coupled vehicles brake at their maximum, and say so."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import Reason, Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import actuation_interval
from solvers import Solution, SolveStatus
from tests.shield.scenes import random_scene

QP_ONLY = ShieldConfig(closed_form=False)


def _platoon() -> tuple[Scene, np.ndarray, np.ndarray]:
    # human 0 <- av 1 <- av 2, plus an independent av 3 behind a stop line
    scene = Scene(
        speed_mps=[20.0, 22.0, 22.0, 10.0],
        controlled=[False, True, True, True],
        pairs=[[1, 0], [2, 1], [3, -1]],
        gap_m=[30.0, 30.0, 40.0],
    )
    return scene, np.array([0.0, 2.0, 2.0, 2.0]), np.array([0.0, 0.2, 0.2, 0.2])


def _failing(status: SolveStatus, x: np.ndarray | None = None):  # type: ignore[no-untyped-def]
    def solve(*_args: object, **_kwargs: object) -> Solution:
        return Solution(x, None, None, status, 0, 0.0, float("nan"), float("nan"), "fake")

    return solve


@pytest.mark.parametrize(
    "status",
    [SolveStatus.INFEASIBLE, SolveStatus.FAILED, SolveStatus.MAX_ITER, SolveStatus.INACCURATE],
)
def test_solver_failure_means_max_braking_for_the_qp_vehicles(
    status: SolveStatus, monkeypatch: pytest.MonkeyPatch
) -> None:
    scene, proposal, risk = _platoon()
    # no rescue backend: this is the path where no solver gives an answer
    shield = Shield(ShieldConfig(allow_speedup=True), rescue_backend=None)
    monkeypatch.setattr(shield._qp, "solve", _failing(status))
    out = shield.filter(scene, accel_mps2=proposal, risk=risk)
    a_lo, _ = actuation_interval(scene.speed_mps, shield.config)
    assert out.status == "fallback"
    np.testing.assert_array_equal(out.fallback, [False, True, True, False])
    np.testing.assert_allclose(out.accel_mps2[1:3], a_lo[1:3])
    assert out.reason[1] == Reason.FALLBACK and out.reason[2] == Reason.FALLBACK
    # The uncoupled vehicle was solved in closed form and is unaffected.
    assert not out.fallback[3] and out.accel_mps2[3] > a_lo[3]


def test_an_answer_that_breaks_a_row_is_not_used(monkeypatch: pytest.MonkeyPatch) -> None:
    scene, proposal, risk = _platoon()
    shield = Shield(QP_ONLY)
    wrong = np.array([2.5, 2.5, 2.5])  # "solved", but far from safe
    monkeypatch.setattr(shield._qp, "solve", _failing(SolveStatus.SOLVED, wrong))
    out = shield.filter(scene, accel_mps2=proposal, risk=risk)
    assert out.status == "fallback" and out.fallback[1] and out.fallback[2]
    assert np.all(np.isfinite(out.accel_mps2))


def test_nan_answer_is_never_returned(monkeypatch: pytest.MonkeyPatch) -> None:
    scene, proposal, risk = _platoon()
    shield = Shield(QP_ONLY, rescue_backend=None)
    monkeypatch.setattr(shield._qp, "solve", _failing(SolveStatus.SOLVED, np.full(3, np.nan)))
    out = shield.filter(scene, accel_mps2=proposal, risk=risk)
    assert np.all(np.isfinite(out.accel_mps2)) and out.fallback[1:].all()


def test_failed_primary_solver_is_rescued_before_the_fallback(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    scene, proposal, risk = _platoon()
    shield = Shield(ShieldConfig(allow_speedup=True))
    monkeypatch.setattr(shield._qp, "solve", _failing(SolveStatus.MAX_ITER))
    out = shield.filter(scene, accel_mps2=proposal, risk=risk)
    assert out.status == "qp" and not out.fallback.any() and shield.qp_rescues == 1


def test_fallback_satisfies_every_row_on_random_safe_scenes() -> None:
    """The proof in docs/shield.md, checked: maximum braking of every controlled vehicle
    satisfies every linear row of every scene that starts in the safe set."""
    rng = np.random.default_rng(3)
    for _ in range(300):
        scene, _, risk = random_scene(rng, QP_ONLY, unsafe_share=0.2)
        a_lo, _ = actuation_interval(scene.speed_mps, QP_ONLY)
        out = Shield(QP_ONLY).filter(scene, accel_mps2=a_lo, risk=risk)
        assert out.rows is not None
        assert np.all(out.rows.violation(np.where(scene.controlled, a_lo, 0.0)) <= 1e-9)

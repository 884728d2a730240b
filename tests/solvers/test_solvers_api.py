"""Backend-independent behaviour: validation, the registry, the shared checks."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import solvers.registry as registry
from solvers import (
    BackendUnavailableError,
    QPProblem,
    QPSolver,
    SolveStatus,
    available_backends,
    make_solver,
)
from solvers.base import RawResult, WarmPoint


def _small() -> dict[str, object]:
    """Fields of a small valid problem (n = 3, m = 2)."""
    return {
        "P": sp.csc_matrix(np.eye(3)),
        "q": np.array([1.0, -1.0, 0.5]),
        "A": sp.csc_matrix(np.array([[1.0, 1.0, 0.0], [0.0, 1.0, 1.0]])),
        "l": np.array([-np.inf, 0.0]),
        "u": np.array([1.0, 0.0]),
        "lb": np.full(3, -1.0),
        "ub": np.full(3, np.inf),
    }


def test_problem_canonicalises_and_copies() -> None:
    """P and A become sorted float64 csc; the caller's arrays are not aliased."""
    fields = _small()
    fields["A"] = sp.csr_matrix(fields["A"])
    q = fields["q"]
    problem = QPProblem(**fields)  # type: ignore[arg-type]
    assert isinstance(problem.A, sp.csc_matrix) and problem.A.has_sorted_indices
    assert problem.P.dtype == np.float64 and (problem.n, problem.m) == (3, 2)
    q[0] = 99.0  # type: ignore[index]
    assert problem.q[0] == 1.0


@pytest.mark.parametrize(
    ("field", "index", "pattern"),
    [("q", 1, r"q\[1\] is NaN"), ("l", 1, r"l\[1\] is NaN"), ("ub", 2, r"ub\[2\] is NaN"),
     ("lb", 0, r"lb\[0\] is NaN")],
)
def test_problem_nan_names_field_and_index(field: str, index: int, pattern: str) -> None:
    """NaN in any vector raises ValueError naming field and index."""
    fields = _small()
    arr = np.array(fields[field], dtype=float)
    arr[index] = np.nan
    fields[field] = arr
    with pytest.raises(ValueError, match=pattern):
        QPProblem(**fields)  # type: ignore[arg-type]


def test_problem_matrix_errors() -> None:
    """NaN in a matrix names its data index and entry; wrong shapes / asymmetry fail."""
    fields = _small()
    A = fields["A"].copy()  # type: ignore[attr-defined]
    A.data[2] = np.nan
    with pytest.raises(ValueError, match=r"A\[2\] \(entry \(\d, \d\)\) is NaN"):
        QPProblem(**{**fields, "A": A})
    with pytest.raises(ValueError, match="P: expected shape"):
        QPProblem(**{**fields, "P": sp.csc_matrix(np.eye(2))})
    with pytest.raises(ValueError, match="not symmetric"):
        QPProblem(**{**fields, "P": sp.csc_matrix(np.triu(np.ones((3, 3))))})
    with pytest.raises(ValueError, match=r"l: expected shape \(2,\)"):
        QPProblem(**{**fields, "l": np.zeros(3)})  # type: ignore[arg-type]


def test_problem_l_greater_than_u_names_row() -> None:
    """l > u (or lb > ub) names the row."""
    fields = _small()
    with pytest.raises(ValueError, match=r"l\[1\] = 2.0 > u\[1\] = 0.0 \(row 1"):
        QPProblem(**{**fields, "l": np.array([-np.inf, 2.0])})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"lb\[2\].*ub\[2\]"):
        QPProblem(**{**fields, "lb": np.array([0.0, 0.0, 5.0]),  # type: ignore[arg-type]
                     "ub": np.array([1.0, 1.0, 1.0])})
    with pytest.raises(ValueError, match=r"l\[0\] is \+inf"):
        QPProblem(**{**fields, "l": np.array([np.inf, 0.0]),  # type: ignore[arg-type]
                     "u": np.array([np.inf, 0.0])})


def test_unknown_backend_lists_names() -> None:
    """The error lists every known backend and its availability."""
    with pytest.raises(ValueError, match="unknown QP backend 'nope'") as info:
        make_solver("nope")
    for name in registry.known_backends():
        assert name in str(info.value)
    assert "available" in str(info.value)


def test_backend_unavailable_is_import_error() -> None:
    """Callers may catch it as ImportError."""
    assert issubclass(BackendUnavailableError, ImportError)


def test_simulated_broken_backend(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Installed-but-failing import: reported as broken, raised with the original error."""
    (tmp_path / "fake_broken_qp_lib.py").write_text(
        "raise ImportError('simulated breakage: libfoo.so not found')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = registry._REGISTRY["osqp"]
    monkeypatch.setitem(registry._REGISTRY, "osqp", registry.BackendSpec(
        spec.module, spec.cls_name, ("fake_broken_qp_lib",), spec.pip))
    info = available_backends()["osqp"]
    assert info.status == "broken" and "simulated breakage" in info.detail
    with pytest.raises(BackendUnavailableError, match="simulated breakage") as exc:
        make_solver("osqp")
    assert isinstance(exc.value.__cause__, ImportError)


def test_simulated_missing_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    """A package that is not installed is 'missing' and the error carries a pip hint."""
    monkeypatch.setitem(registry._REGISTRY, "osqp", registry.BackendSpec(
        "solvers.backends.osqp_", "OSQPSolver", ("no_such_qp_package_xyz",), "osqp>=1.0"))
    assert available_backends()["osqp"].status == "missing"
    with pytest.raises(BackendUnavailableError, match="pip install osqp"):
        make_solver("osqp")


def test_import_is_lazy() -> None:
    """Importing solvers (and probing nothing) imports no solver library."""
    code = textwrap.dedent("""
        import sys
        import solvers
        heavy = {"osqp", "cvxpy", "qpsolvers", "clarabel", "piqp", "proxsuite", "daqp"}
        loaded = sorted(heavy & {m.split(".")[0] for m in sys.modules})
        assert not loaded, loaded
    """)
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parents[2])


class _FakeSolver(QPSolver):
    """Backend returning a scripted RawResult; records the warm points it was given."""

    name = "fake"

    def __init__(self, x: np.ndarray, **settings: object) -> None:
        super().__init__(**settings)
        self.x = x
        self.warm_seen: list[WarmPoint | None] = []

    def _allowed_settings(self) -> Iterable[str]:
        return ()

    def _setup_backend(self) -> None:
        pass

    def _update_backend(self, changed: frozenset[str]) -> None:
        pass

    def _solve_backend(self, warm: WarmPoint | None) -> RawResult:
        self.warm_seen.append(warm)
        st = self.state
        return RawResult(SolveStatus.SOLVED, self.x.copy(), np.zeros(st.m), np.zeros(st.n),
                         1, 1e-6, "fake: solved")


def test_violating_solved_answer_becomes_inaccurate() -> None:
    """A backend 'solved' that violates a constraint by more than primal_tol."""
    problem = QPProblem(**_small())  # type: ignore[arg-type]
    solver = _FakeSolver(np.array([0.0, 2e-6, 0.0]), primal_tol=1e-6)  # row 1: u = 0
    solver.setup(problem)
    sol = solver.solve()
    assert sol.status is SolveStatus.INACCURATE and sol.x is None and sol.y is None
    assert sol.primal_residual == pytest.approx(2e-6)
    assert "primal residual" in sol.message and "primal_tol" in sol.message
    assert solver.warm_seen == [None]
    solver.x = np.array([0.0, 0.0, 0.0])
    ok = solver.solve()
    assert ok.solved and ok.primal_residual == 0.0
    assert ok.dual_residual == pytest.approx(1.0)  # |P x + q|_inf with zero duals
    solver.solve(warm_start=True)
    assert solver.warm_seen[-1] is not None
    np.testing.assert_array_equal(solver.warm_seen[-1][0], ok.x)
    solver.solve(warm_start=False)
    assert solver.warm_seen[-1] is None


def test_settings_and_lifecycle_errors() -> None:
    """Bad primal_tol, solve/problem before setup, a non-QPProblem setup."""
    with pytest.raises(ValueError, match="primal_tol"):
        _FakeSolver(np.zeros(3), primal_tol=-1.0)
    solver = _FakeSolver(np.zeros(3))
    with pytest.raises(RuntimeError, match="setup"):
        solver.solve()
    with pytest.raises(RuntimeError, match="setup"):
        _ = solver.problem
    with pytest.raises(TypeError, match="QPProblem"):
        solver.setup("not a problem")  # type: ignore[arg-type]


def test_update_rejects_asymmetric_P_data() -> None:
    """P_data must keep P symmetric (full storage)."""
    P = sp.csc_matrix(np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 1.0]]))
    problem = QPProblem(**{**_small(), "P": P})
    solver = _FakeSolver(np.zeros(3))
    solver.setup(problem)
    data = problem.P.data.copy()
    data[1] = 5.0  # entry (1, 0) but not (0, 1)
    with pytest.raises(ValueError, match="symmetric"):
        solver.update(P_data=data)

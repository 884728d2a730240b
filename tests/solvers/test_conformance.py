"""Conformance suite: every available backend against the cvxpy reference.

Parametrised over the backends that ``available_backends()`` reports as available; a
backend that is installed but broken fails ``test_no_backend_is_broken`` instead of
silently dropping out of the suite.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import scipy.sparse as sp

from solvers import QPProblem, Solution, SolveStatus, available_backends, make_solver
from tests.solvers.random_qp import (
    infeasible_qps,
    random_feasible_qp,
    random_feasible_qp_with_point,
)

BACKENDS = sorted(n for n, info in available_backends().items() if info.status == "available")
# Backends whose status tells primal infeasibility apart from other failures.
DETECT_INFEASIBLE = {"osqp", "clarabel", "piqp", "proxqp", "cvxpy"}
SIZES = [(5, 4, 1), (12, 10, 3), (30, 25, 5)]
SEEDS = [0, 1]
X_TOL = 1e-6

pytestmark = pytest.mark.skipif("cvxpy" not in BACKENDS, reason="reference backend missing")


@functools.cache
def _case(seed: int, size: tuple[int, int, int]) -> tuple[QPProblem, Solution]:
    """A random feasible QP and its reference solution (cached across backends)."""
    problem = random_feasible_qp(np.random.default_rng(seed), *size)
    return problem, _solve("cvxpy", problem)


def _solve(name: str, problem: QPProblem) -> Solution:
    """Fresh setup + solve; asserts SOLVED."""
    solver = make_solver(name)
    solver.setup(problem)
    sol = solver.solve()
    assert sol.status is SolveStatus.SOLVED, (name, sol.message)
    return sol


def _assert_close(sol: Solution, ref: Solution, tol: float = X_TOL) -> None:
    """x agrees with the reference; our residuals are small."""
    assert sol.x is not None and ref.x is not None
    err = float(np.max(np.abs(sol.x - ref.x)))
    assert err <= tol, f"{sol.backend}: |x - x_ref|_inf = {err:.3g}"
    assert sol.primal_residual <= 1e-6
    assert sol.dual_residual <= 1e-5, f"{sol.backend}: dual residual {sol.dual_residual:.3g}"


def test_no_backend_is_broken() -> None:
    """An installed backend that fails to import must be reported, not skipped."""
    broken = {n: i.detail for n, i in available_backends().items() if i.status == "broken"}
    assert not broken, f"broken QP backends: {broken}"


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("size", SIZES, ids=lambda s: "n{}_mi{}_me{}".format(*s))
def test_random_feasible_matches_reference(
    backend: str, seed: int, size: tuple[int, int, int]
) -> None:
    """Random strictly convex QPs (equalities, inequalities, infinite sides, box)."""
    problem, ref = _case(seed, size)
    sol = _solve(backend, problem)
    _assert_close(sol, ref)
    assert sol.y is not None and sol.y.shape == (problem.m,)
    assert sol.z_box is not None and sol.z_box.shape == (problem.n,)
    assert sol.backend == backend and sol.solve_time_s > 0


@pytest.mark.parametrize("backend", BACKENDS)
def test_box_only_and_unconstrained(backend: str) -> None:
    """m = 0 with box bounds, and no constraints at all."""
    P = sp.csc_matrix(np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 3.0]]))
    q = np.array([-3.0, 0.0, 4.0])
    box = QPProblem.build(P, q, lb=[-1.0, -1.0, -1.0], ub=[1.0, np.inf, 1.0])
    _assert_close(_solve(backend, box), _solve("cvxpy", box))
    free = QPProblem.build(P, q)  # OSQP: nothing active, no polishing, refine_interior
    _assert_close(_solve(backend, free), _solve("cvxpy", free))


@pytest.mark.skipif("osqp" not in BACKENDS, reason="osqp missing")
def test_osqp_accuracy_fallbacks() -> None:
    """OSQP's own extras: interior refinement and the tighter retry after a failed polish.

    Without them the answer is eps-accurate only; the shared check must then either
    pass or downgrade to INACCURATE (never a SOLVED x off the constraints).
    """
    P = sp.csc_matrix(np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [0.0, 0.0, 3.0]]))
    free = QPProblem.build(P, [-3.0, 0.0, 4.0])
    ref = _solve("cvxpy", free)
    solver = make_solver("osqp", refine_interior=False, eps_abs=1e-5, eps_rel=1e-5)
    solver.setup(free)
    rough = solver.solve()
    assert rough.solved and rough.x is not None and ref.x is not None
    assert 1e-8 < np.max(np.abs(rough.x - ref.x)) < 1e-4  # eps-accurate only
    problem = random_feasible_qp(np.random.default_rng(1007), 30, 25, 5)  # polish fails
    ref = _solve("cvxpy", problem)
    _assert_close(_solve("osqp", problem), ref)
    solver = make_solver("osqp", retry_tighter=False)
    solver.setup(problem)
    sol = solver.solve()
    if sol.solved:
        assert sol.primal_residual <= 1e-6
    else:
        assert sol.status is SolveStatus.INACCURATE and sol.x is None
        assert "primal residual" in sol.message


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind", sorted(infeasible_qps(np.random.default_rng(0))))
def test_infeasible(backend: str, kind: str) -> None:
    """Never SOLVED (and never an x) for an infeasible QP; INFEASIBLE where detectable."""
    problem = infeasible_qps(np.random.default_rng(0))[kind]
    solver = make_solver(backend)
    solver.setup(problem)
    sol = solver.solve()
    assert sol.status is not SolveStatus.SOLVED
    assert sol.x is None and sol.y is None and sol.z_box is None
    if backend in DETECT_INFEASIBLE:
        assert sol.status is SolveStatus.INFEASIBLE, sol.message


@pytest.mark.parametrize("backend", BACKENDS)
def test_unbounded_is_not_solved(backend: str) -> None:
    """A dual infeasible (unbounded) QP is never SOLVED."""
    problem = QPProblem.build(sp.csc_matrix(np.diag([0.0, 1.0])), [-1.0, 0.0],
                              lb=[0.0, -1.0], ub=[np.inf, 1.0])
    solver = make_solver(backend)
    solver.setup(problem)
    sol = solver.solve()
    assert sol.status is not SolveStatus.SOLVED and sol.x is None
    if backend in {"osqp", "clarabel", "piqp", "cvxpy"}:
        assert sol.status is SolveStatus.DUAL_INFEASIBLE, sol.message


def _perturbed_vectors(problem: QPProblem, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """New q and widened (still feasible) bounds, keeping equality rows."""
    eq = problem.l == problem.u
    widen = rng.uniform(0.0, 0.3, problem.m) * ~eq
    return {
        "q": problem.q + rng.normal(size=problem.n),
        "l": problem.l - widen,
        "u": problem.u + widen,
        "lb": problem.lb - rng.uniform(0.0, 0.3, problem.n),
        "ub": problem.ub + rng.uniform(0.0, 0.3, problem.n),
    }


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", SEEDS)
def test_warm_resolve_after_update_matches_fresh_setup(backend: str, seed: int) -> None:
    """update + warm solve == fresh setup with the updated data (to 1e-6)."""
    rng = np.random.default_rng(100 + seed)
    problem = random_feasible_qp(rng, 15, 12, 2)
    solver = make_solver(backend)
    solver.setup(problem)
    assert solver.solve().solved
    for _ in range(3):
        new = _perturbed_vectors(solver.problem, rng)
        solver.update(**new)
        warm = solver.solve(warm_start=True)
        updated = QPProblem(problem.P, new["q"], problem.A, new["l"], new["u"],
                            new["lb"], new["ub"])
        np.testing.assert_array_equal(solver.problem.q, updated.q)
        _assert_close(warm, _solve(backend, updated))
        _assert_close(solver.solve(warm_start=False), warm)


@pytest.mark.parametrize("backend", BACKENDS)
def test_update_matrix_data(backend: str) -> None:
    """A_data / P_data updates (same pattern) match a fresh setup and the reference."""
    rng = np.random.default_rng(7)
    problem, x0 = random_feasible_qp_with_point(rng, 12, 9, 2)
    solver = make_solver(backend)
    solver.setup(problem)
    assert solver.solve().solved
    A_new = problem.A.copy()
    A_new.data = A_new.data * rng.uniform(0.5, 1.5, A_new.nnz)
    shift = A_new @ x0 - problem.A @ x0  # keep x0 feasible: move the bounds with A
    l_new, u_new = problem.l + shift, problem.u + shift
    P_cols = np.repeat(np.arange(problem.n), np.diff(problem.P.indptr))
    P_data = 2.0 * problem.P.data + (problem.P.indices == P_cols)  # stays symmetric PD
    solver.update(A_data=A_new.data, l=l_new, u=u_new, P_data=P_data)
    sol = solver.solve()
    P_new = problem.P.copy()
    P_new.data = P_data
    updated = QPProblem(P_new, problem.q, A_new, l_new, u_new, problem.lb, problem.ub)
    assert (solver.problem.A != updated.A).nnz == 0
    assert (solver.problem.P != updated.P).nnz == 0
    _assert_close(sol, _solve("cvxpy", updated))
    _assert_close(sol, _solve(backend, updated))


@pytest.mark.parametrize("backend", BACKENDS)
def test_bad_update_raises_and_changes_nothing(backend: str) -> None:
    """Wrong length / NaN / l > u in update raise ValueError naming field and index."""
    problem = random_feasible_qp(np.random.default_rng(3), 6, 4, 1)
    solver = make_solver(backend)
    solver.setup(problem)
    q_bad = problem.q.copy()
    q_bad[2] = np.nan
    with pytest.raises(ValueError, match=r"q\[2\]"):
        solver.update(q=q_bad)
    with pytest.raises(ValueError, match="A_data"):
        solver.update(A_data=np.ones(problem.A.nnz + 1))
    P_bad = problem.P.data.copy()
    P_bad[1] = np.nan
    with pytest.raises(ValueError, match=r"P_data\[1\]"):
        solver.update(P_data=P_bad)
    l_bad, u_bad = np.full(problem.m, -np.inf), np.full(problem.m, np.inf)
    l_bad[1], u_bad[1] = 1.0, 0.0
    with pytest.raises(ValueError, match=r"l\[1\].*u\[1\]"):
        solver.update(q=problem.q + 1.0, l=l_bad, u=u_bad)
    with pytest.raises(ValueError, match=r"ub\[0\]"):
        solver.update(ub=np.full(problem.n, -np.inf))
    np.testing.assert_array_equal(solver.problem.q, problem.q)  # nothing applied
    with pytest.raises(ValueError, match=r"unknown setting.*not_a_setting"):
        make_solver(backend, not_a_setting=1)

"""Reference backend: cvxpy with Clarabel, tight tolerances, a DPP-compiled problem.

The cvxpy Problem is built once in ``setup`` with Parameters for ``q``, the finite
sides of ``l`` / ``u`` / ``lb`` / ``ub`` and the values of ``A`` (DPP form:
``A x = S @ multiply(a, G @ x)`` with constant 0/1 gather ``G`` (nnz x n) and scatter
``S`` (m x nnz) matrices), so an update only sets Parameter values and cvxpy reuses its
compiled canonicalisation. ``P`` is a constant: an update of ``P_data`` rebuilds the
problem, as does an update that changes which sides are finite or which rows are
equalities (the constraint structure). Infinite sides are never sent to the solver.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any, ClassVar

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from solvers.base import QPSolver, RawResult, WarmPoint
from solvers.solution import SolveStatus

_STATUS = {
    cp.OPTIMAL: SolveStatus.SOLVED,
    cp.OPTIMAL_INACCURATE: SolveStatus.INACCURATE,
    cp.INFEASIBLE: SolveStatus.INFEASIBLE,
    cp.INFEASIBLE_INACCURATE: SolveStatus.INFEASIBLE,
    cp.UNBOUNDED: SolveStatus.DUAL_INFEASIBLE,
    cp.UNBOUNDED_INACCURATE: SolveStatus.DUAL_INFEASIBLE,
    cp.USER_LIMIT: SolveStatus.MAX_ITER,
}


def _structure(l: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # noqa: E741
    """Rows that are equalities, have a finite upper side, have a finite lower side."""
    eq = (l == u) & np.isfinite(l)
    return (np.flatnonzero(eq), np.flatnonzero(np.isfinite(u) & ~eq),
            np.flatnonzero(np.isfinite(l) & ~eq))


class CvxpySolver(QPSolver):
    """cvxpy + Clarabel reference solver (slow, accurate; not for the control loop).

    Defaults: Clarabel gap and feasibility tolerances 1e-12, so that it can serve as
    the reference the other backends are compared against to 1e-6 (at 1e-10 its x
    was measured 1.2e-6 from an exact active-set solution).
    """

    name: ClassVar[str] = "cvxpy"
    default_settings: ClassVar[dict[str, Any]] = {
        "tol_gap_abs": 1e-12,
        "tol_gap_rel": 1e-12,
        "tol_feas": 1e-12,
    }

    def _allowed_settings(self) -> Iterable[str]:
        """Clarabel settings (cvxpy forwards them) plus cvxpy's ``verbose``."""
        names = [k for k in dir(clarabel.DefaultSettings()) if not k.startswith("_")]
        return [k for k in names if k != "default"]

    def _setup_backend(self) -> None:
        """Build the parametrised cvxpy problem for the current structure."""
        st = self.state
        self._key = self._structure_key()
        rows, box = self._key[0], self._key[1]
        n, A = st.n, st.A
        x = cp.Variable(n)
        self._x = x
        self._q = cp.Parameter(n)
        objective = self._q @ x
        if st.P.nnz:
            objective = objective + 0.5 * cp.quad_form(x, cp.psd_wrap(sp.csc_matrix(st.P)))
        self._a = cp.Parameter(A.nnz) if A.nnz else None
        w = None
        if self._a is not None:
            cols = np.repeat(np.arange(n), np.diff(A.indptr))
            k = np.arange(A.nnz)
            gather = sp.csc_matrix((np.ones(A.nnz), (k, cols)), shape=(A.nnz, n))
            self._scatter = sp.csr_matrix((np.ones(A.nnz), (A.indices, k)),
                                          shape=(st.m, A.nnz))
            w = cp.multiply(self._a, gather @ x)
        self._params: list[tuple[cp.Parameter, str, np.ndarray]] = []
        self._cons: list[tuple[cp.Constraint, str, np.ndarray, float]] = []
        # (row indices, bound field, dual target) for: equalities, upper sides, lower sides.
        eq, up, lo = rows
        beq, bup, blo = box
        groups = [(eq, "l", "y"), (up, "u", "y"), (lo, "l", "y"),
                  (beq, "lb", "z"), (bup, "ub", "z"), (blo, "lb", "z")]
        for g, (idx, field, target) in enumerate(groups):
            if not idx.size:
                continue
            par = cp.Parameter(idx.size)
            lhs = self._rows_of(w, idx) if target == "y" else x[idx]
            kind = g % 3  # 0: ==, 1: <=, 2: >=
            con = lhs == par if kind == 0 else (lhs <= par if kind == 1 else lhs >= par)
            self._params.append((par, field, idx))
            # cvxpy's dual of "lhs >= par" is >= 0 for the lower side: negate it.
            self._cons.append((con, target, idx, -1.0 if kind == 2 else 1.0))
        self._prob = cp.Problem(cp.Minimize(objective), [c for c, *_ in self._cons])
        self._push_values()

    def _rows_of(self, w: Any, idx: np.ndarray) -> Any:
        """The cvxpy expression ``(A x)[idx]`` given ``w = multiply(a, gather @ x)``."""
        if w is None:  # A has no stored entries
            return cp.Constant(np.zeros(idx.size))
        return self._scatter[idx] @ w

    def _structure_key(self) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
        """Equality / finite-side pattern of the rows and of the box."""
        st = self.state
        return _structure(st.l, st.u), _structure(st.lb, st.ub)

    def _push_values(self) -> None:
        """Copy the current data into the Parameters."""
        st = self.state
        self._q.value = st.q
        if self._a is not None:
            self._a.value = st.A.data
        for par, field, idx in self._params:
            par.value = getattr(st, field)[idx]

    def _update_backend(self, changed: frozenset[str]) -> None:
        """Set Parameters, or rebuild when P or the constraint structure changed."""
        if "P_data" in changed:
            self._setup_backend()
            return
        if changed & {"l", "u", "lb", "ub"}:
            key = self._structure_key()
            old = (*self._key[0], *self._key[1])
            if not all(np.array_equal(a, b) for a, b in zip((*key[0], *key[1]), old,
                                                            strict=True)):
                self._setup_backend()
                return
        self._push_values()

    def _solve_backend(self, warm: WarmPoint | None) -> RawResult:
        """Solve with Clarabel through cvxpy and map status and duals."""
        st = self.state
        t0 = time.perf_counter()
        try:
            self._prob.solve(solver=cp.CLARABEL, **self.settings)
        except cp.error.SolverError as exc:
            return RawResult(SolveStatus.FAILED, None, None, None, 0,
                             time.perf_counter() - t0, f"cvxpy: {exc}")
        elapsed = time.perf_counter() - t0
        status = _STATUS.get(self._prob.status, SolveStatus.FAILED)
        stats = self._prob.solver_stats
        iters = int(stats.num_iters) if stats is not None and stats.num_iters else 0
        msg = f"cvxpy/clarabel: {self._prob.status}"
        if self._x.value is None:
            return RawResult(status, None, None, None, iters, elapsed, msg)
        y, z = np.zeros(st.m), np.zeros(st.n)
        for con, target, idx, sign in self._cons:
            dual = con.dual_value
            if dual is None:
                return RawResult(status, np.array(self._x.value), None, None, iters,
                                 elapsed, msg + " (no dual values)")
            (y if target == "y" else z)[idx] += sign * np.asarray(dual).reshape(-1)
        return RawResult(status, np.array(self._x.value, dtype=np.float64), y, z, iters,
                         elapsed, msg)

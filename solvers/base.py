"""The backend-independent solver interface: :class:`QPSolver`.

A backend subclasses :class:`QPSolver` and implements four hooks:

* ``_allowed_settings()``: names of the backend settings it accepts (may import
  the backend library; this runs when the solver is constructed);
* ``_setup_backend()``: build whatever is persistent from ``self._state``;
* ``_update_backend(changed)``: push the fields named in ``changed`` to it;
* ``_solve_backend(warm)``: run the backend and return a :class:`RawResult`.

Everything else (validation, residual checks, the SOLVED -> INACCURATE downgrade,
warm-start bookkeeping) lives here, once.
"""

from __future__ import annotations

import abc
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import scipy.sparse as sp

from solvers._checks import dual_residual, primal_residual, stacked_primal_residual
from solvers._state import DENSE_RESIDUAL_MAX_ENTRIES, DenseCopies, ProblemState
from solvers._validation import as_vector, check_bound_pair, check_finite, check_matrix_data
from solvers.problem import QPProblem
from solvers.solution import Solution, SolveStatus

DEFAULT_PRIMAL_TOL = 1e-6
"""Default absolute tolerance of the shared primal feasibility check."""


@dataclass
class RawResult:
    """What a backend hook returns; the base class turns it into a :class:`Solution`.

    ``status`` is the backend's own verdict mapped to :class:`SolveStatus` (SOLVED
    meaning "the backend claims an optimum"); x/y/z_box may be given for any status.
    """

    status: SolveStatus
    x: np.ndarray | None
    y: np.ndarray | None
    z_box: np.ndarray | None
    iterations: int
    solve_time_s: float
    message: str = ""


WarmPoint = tuple[np.ndarray, np.ndarray, np.ndarray]
"""(x, y, z_box) of the last SOLVED solution."""


class QPSolver(abc.ABC):
    """Persistent QP solver: ``setup`` once, then ``update`` / ``solve`` at control rate.

    Settings common to every backend: ``primal_tol`` (absolute tolerance of the
    shared primal feasibility check, default 1e-6). Other keyword settings go to
    the backend; an unknown one raises ``ValueError`` naming it.
    """

    name: ClassVar[str] = ""
    default_settings: ClassVar[dict[str, Any]] = {}

    def __init__(self, **settings: Any) -> None:
        """Validate and store ``settings`` (backend defaults, overridden by these)."""
        tol = settings.pop("primal_tol", DEFAULT_PRIMAL_TOL)
        if not isinstance(tol, (int, float)) or not tol > 0 or not np.isfinite(tol):
            raise ValueError(f"{self.name}: primal_tol must be a positive float, got {tol!r}")
        self.primal_tol = float(tol)
        allowed = set(self._allowed_settings())
        unknown = sorted(set(settings) - allowed)
        if unknown:
            raise ValueError(
                f"{self.name}: unknown setting(s) {unknown}; accepted: "
                f"{sorted(allowed | {'primal_tol'})}"
            )
        self.settings: dict[str, Any] = {**self.default_settings, **settings}
        self._state: ProblemState | None = None
        self._problem: QPProblem | None = None
        self._warm: WarmPoint | None = None
        self._P_transpose: np.ndarray | None = None

    # ----------------------------------------------------------------- hooks
    @abc.abstractmethod
    def _allowed_settings(self) -> Iterable[str]:
        """Names of the backend settings this backend accepts."""

    @abc.abstractmethod
    def _setup_backend(self) -> None:
        """Build the backend's persistent data from ``self.state``."""

    @abc.abstractmethod
    def _update_backend(self, changed: frozenset[str]) -> None:
        """Push the fields in ``changed`` (q, l, u, lb, ub, P_data, A_data) to the backend."""

    @abc.abstractmethod
    def _solve_backend(self, warm: WarmPoint | None) -> RawResult:
        """Solve the current problem, warm-started from ``warm`` when it is given."""

    # ------------------------------------------------------------ public API
    @property
    def state(self) -> ProblemState:
        """The working copy of the current problem (``RuntimeError`` before setup)."""
        if self._state is None:
            raise RuntimeError(f"{self.name}: call setup(problem) first")
        return self._state

    @property
    def problem(self) -> QPProblem:
        """The current problem, including every update since ``setup``."""
        st = self.state
        if self._problem is None:
            self._problem = QPProblem(st.P, st.q, st.A, st.l, st.u, st.lb, st.ub)
        return self._problem

    def setup(self, problem: QPProblem) -> None:
        """Fix the sparsity pattern of ``P`` and ``A`` and build the backend's workspace."""
        if not isinstance(problem, QPProblem):
            raise TypeError(f"setup expects a QPProblem, got {type(problem).__name__}")
        A = problem.A.copy()
        self._state = ProblemState(
            P=problem.P.copy(), A=A, AT=A.T, q=problem.q.copy(), l=problem.l.copy(),
            u=problem.u.copy(), lb=problem.lb.copy(), ub=problem.ub.copy(),
        )
        if problem.n * (problem.n + problem.m) <= DENSE_RESIDUAL_MAX_ENTRIES:
            self._state.dense = DenseCopies.of(self._state)
        self._problem = problem
        self._warm = None
        self._P_transpose = _transpose_permutation(problem.P)
        self._setup_backend()

    def update(
        self,
        *,
        q: np.ndarray | None = None,
        l: np.ndarray | None = None,  # noqa: E741
        u: np.ndarray | None = None,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
        P_data: np.ndarray | None = None,
        A_data: np.ndarray | None = None,
    ) -> None:
        """Change problem data in place; the sparsity pattern stays that of ``setup``.

        ``P_data`` / ``A_data`` are new values of the stored nonzeros in the order of
        ``problem.P.data`` / ``problem.A.data``. Everything is validated before anything
        is changed; a bad value raises ``ValueError`` naming the field and index.
        """
        st = self.state
        new: dict[str, np.ndarray] = {}
        if q is not None:
            new["q"] = as_vector(q, "q", st.n)
            check_finite(new["q"], "q")
        for lo_name, hi_name, lo, hi, size in (("l", "u", l, u, st.m), ("lb", "ub", lb, ub, st.n)):
            if lo is None and hi is None:
                continue
            lo_v = getattr(st, lo_name) if lo is None else as_vector(lo, lo_name, size)
            hi_v = getattr(st, hi_name) if hi is None else as_vector(hi, hi_name, size)
            check_bound_pair(lo_v, hi_v, lo_name, hi_name)
            if lo is not None:
                new[lo_name] = lo_v
            if hi is not None:
                new[hi_name] = hi_v
        if P_data is not None:
            new["P_data"] = as_vector(P_data, "P_data", st.P.nnz)
            check_matrix_data(st.P, new["P_data"], "P_data")
            self._check_P_symmetric(new["P_data"])
        if A_data is not None:
            new["A_data"] = as_vector(A_data, "A_data", st.A.nnz)
            check_matrix_data(st.A, new["A_data"], "A_data")
        if not new:
            return
        for key, value in new.items():
            if key == "P_data":
                st.P.data[:] = value
                if st.dense is not None:
                    st.dense.P[st.dense.P_rows, st.dense.P_cols] = value
            elif key == "A_data":
                st.A.data[:] = value  # st.AT shares this buffer
                if st.dense is not None:
                    st.dense.A[st.dense.A_rows, st.dense.A_cols] = value
            else:
                setattr(st, key, value)
        if st.dense is not None and not new.keys().isdisjoint(("l", "u", "lb", "ub")):
            st.dense.set_bounds(st)
        self._problem = None
        self._update_backend(frozenset(new))

    def solve(self, *, warm_start: bool = True) -> Solution:
        """Solve the current problem and check the answer against its constraints.

        With ``warm_start`` the backend starts from the last SOLVED solution (x and
        duals) when there is one. A backend "solved" whose primal residual exceeds
        ``primal_tol`` is reported INACCURATE; x/y/z_box are ``None`` unless SOLVED.
        """
        raw = self._solve_backend(self._warm if warm_start else None)
        return self._finish(raw)

    # -------------------------------------------------------------- helpers
    def _finish(self, raw: RawResult) -> Solution:
        """Compute our residuals, apply the acceptance check, record the warm point."""
        st = self.state
        status, message = raw.status, raw.message
        pres = dres = float("nan")
        if raw.x is not None:
            d = st.dense
            if d is None:
                pres = primal_residual(st.A, raw.x, st.l, st.u, st.lb, st.ub)
            else:
                pres = stacked_primal_residual(d.AI, raw.x, d.lo, d.hi)
            if raw.y is not None and raw.z_box is not None:
                P, AT = (st.P, st.AT) if d is None else (d.P, d.A.T)
                dres = dual_residual(P, AT, st.q, raw.x, raw.y, raw.z_box)
        if status is SolveStatus.SOLVED and not pres <= self.primal_tol:
            status = SolveStatus.INACCURATE
            message = (
                f"{message}; " if message else ""
            ) + f"primal residual {pres:.3g} exceeds primal_tol {self.primal_tol:.3g}"
        elif status is SolveStatus.SOLVED and (raw.y is None or raw.z_box is None):
            status, message = SolveStatus.FAILED, f"{message} (backend returned no duals)"
        if status is not SolveStatus.SOLVED:
            return Solution(None, None, None, status, raw.iterations, raw.solve_time_s,
                            pres, dres, self.name, message)
        assert raw.x is not None and raw.y is not None and raw.z_box is not None
        for arr in (raw.x, raw.y, raw.z_box):
            arr.setflags(write=False)
        self._warm = (raw.x, raw.y, raw.z_box)
        return Solution(raw.x, raw.y, raw.z_box, status, raw.iterations, raw.solve_time_s,
                        pres, dres, self.name, message)

    def _check_P_symmetric(self, data: np.ndarray) -> None:
        """Reject ``P_data`` that would make ``P`` non-symmetric."""
        perm = self._P_transpose
        st = self.state
        if perm is None:  # pattern not symmetric: check the assembled matrix
            from solvers._validation import check_symmetric

            trial = st.P.copy()
            trial.data[:] = data
            check_symmetric(trial, "P_data")
            return
        diff = np.abs(data - data[perm])
        k = int(np.argmax(diff)) if diff.size else 0
        if diff.size and diff[k] > 1e-9 * max(1.0, float(np.max(np.abs(data)))):
            raise ValueError(
                f"P_data[{k}] = {data[k]!r} differs from its symmetric partner "
                f"P_data[{int(perm[k])}] = {data[perm[k]]!r}; P must stay symmetric"
            )


def _transpose_permutation(P: sp.csc_matrix) -> np.ndarray | None:
    """Index map ``perm`` with ``P.T.data == P.data[perm]`` (same pattern), or None."""
    marker = P.copy()
    marker.data = np.arange(1, P.nnz + 1, dtype=np.float64)
    T = sp.csc_matrix(marker.T)
    T.sort_indices()
    if not (np.array_equal(T.indptr, P.indptr) and np.array_equal(T.indices, P.indices)):
        return None
    return (T.data - 1).astype(np.intp)

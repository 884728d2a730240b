"""The joint QP over coupled controlled vehicles, with a persistent solver workspace.

    minimise   sum_i w_i (a_i - p_i)^2
    subject to a_f - kappa_k a_l <= b_k     (barrier rows)
               a_lo_i <= a_i <= ub_i        (actuation, speed >= 0, speed limit, no speed-up)

The sparsity pattern (which vehicle is in which row) changes only when the
relations between controlled vehicles change, so the workspace is set up once
per pattern and later calls only update values and warm-start.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from rarl_safe.shield._qp_rows import tightest_rows
from solvers import QPProblem, QPSolver, Solution, make_solver

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass
class _Pattern:
    n: int
    follower_col: IntArray
    leader_col: IntArray
    order: IntArray  # COO entry order -> CSC data order
    coupled_entries: IntArray  # rows that carry a leader entry

    def matches(self, n: int, follower_col: IntArray, leader_col: IntArray) -> bool:
        return (
            n == self.n
            and np.array_equal(follower_col, self.follower_col)
            and np.array_equal(leader_col, self.leader_col)
        )


@dataclass
class JointQP:
    """Persistent joint QP of the shield on one solver backend."""

    backend: str = "osqp"
    settings: dict[str, Any] = field(default_factory=dict)
    setups: int = 0
    """How many times the workspace was (re)built: once per new sparsity pattern."""
    _solver: QPSolver | None = None
    _pattern: _Pattern | None = None
    _row_vars: tuple[IntArray, IntArray, bool] | None = None  # (columns, leaders, duplicates)

    def __post_init__(self) -> None:
        # Build the solver now so a missing or broken backend fails at Shield construction.
        self._solver = make_solver(self.backend, **self.settings)

    @property
    def solver(self) -> QPSolver:
        """The backend's persistent solver."""
        assert self._solver is not None
        return self._solver

    def parallel_free(
        self, follower_col: IntArray, leader_col: IntArray, kappa: FloatArray, bound: FloatArray
    ) -> NDArray[np.bool_] | None:
        """Which rows to send (see ``_qp_rows.tightest_rows``), or None for all of them.

        Rows can be parallel only where more rows share their variables than one relation
        gives (one row without a leader variable, two with one: its A and B rows, whose
        coefficients differ); that is structural, so it is checked once per pattern and the
        sort is paid only where it can matter."""
        got = self._row_vars
        if got is None or not (
            np.array_equal(follower_col, got[0]) and np.array_equal(leader_col, got[1])
        ):
            order = np.lexsort((leader_col, follower_col))
            f, ld = follower_col[order], leader_col[order]
            start = np.ones(f.size, dtype=bool)
            start[1:] = (f[1:] != f[:-1]) | (ld[1:] != ld[:-1])
            first = np.flatnonzero(start)
            size = np.diff(np.append(first, f.size))
            dup = bool(np.count_nonzero(size > np.where(ld[first] < 0, 1, 2)))
            got = self._row_vars = (follower_col.copy(), leader_col.copy(), dup)
        if not got[2]:
            return None
        return tightest_rows(follower_col, leader_col, kappa, bound)

    def solve(
        self,
        target: FloatArray,
        weight: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        follower_col: IntArray,
        leader_col: IntArray,
        kappa: FloatArray,
        bound: FloatArray,
    ) -> Solution:
        """Solve for the n local variables; columns index ``target``'s entries."""
        assert self._solver is not None
        n, n_rows = target.shape[0], follower_col.shape[0]
        coupled = np.flatnonzero(leader_col >= 0)
        data = np.concatenate([np.ones(n_rows), -kappa[coupled]])
        q = -weight * target
        neg_inf = np.full(n_rows, -np.inf)
        pattern = self._pattern
        if pattern is None or not pattern.matches(n, follower_col, leader_col):
            row_idx = np.concatenate([np.arange(n_rows), coupled])
            col_idx = np.concatenate([follower_col, leader_col[coupled]])
            order = np.lexsort((row_idx, col_idx))
            indptr = np.zeros(n + 1, dtype=np.int64)
            np.cumsum(np.bincount(col_idx, minlength=n), out=indptr[1:])
            a_mat = sp.csc_matrix((data[order], row_idx[order], indptr), shape=(n_rows, n))
            p_mat = sp.csc_matrix(
                (weight.astype(float), np.arange(n), np.arange(n + 1)), shape=(n, n)
            )
            problem = QPProblem(P=p_mat, q=q, A=a_mat, l=neg_inf, u=bound, lb=lower, ub=upper)
            self._solver.setup(problem)
            self._pattern = _Pattern(n, follower_col.copy(), leader_col.copy(), order, coupled)
            self.setups += 1
        else:
            # Matrix updates make OSQP refactorise: send only values that changed.
            a_data = data[pattern.order]
            current = self._solver.state  # the stored arrays, without re-validation
            self._solver.update(
                q=q,
                u=bound,
                lb=lower,
                ub=upper,
                P_data=None if np.array_equal(weight, current.P.data) else weight,
                A_data=None if np.array_equal(a_data, current.A.data) else a_data,
            )
        return self._solver.solve(warm_start=True)

"""Mutable per-solver working copy of the problem (:class:`ProblemState`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass
class ProblemState:
    """Mutable working copy of the current problem, owned by one solver."""

    P: sp.csc_matrix
    A: sp.csc_matrix
    AT: sp.csr_matrix  # transposed view of A sharing A.data
    q: np.ndarray
    l: np.ndarray  # noqa: E741 - the standard QP name
    u: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    dense: DenseCopies | None = None  # for fast residuals on small problems

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.q.shape[0])

    @property
    def m(self) -> int:
        """Number of linear constraint rows."""
        return int(self.l.shape[0])


@dataclass
class DenseCopies:
    """Dense copies of P and A (kept in sync with updates) for small problems."""

    P: np.ndarray
    AI: np.ndarray  # [A; I], so one product gives A x and x
    A: np.ndarray  # view of AI[:m]
    lo: np.ndarray  # [l; lb]
    hi: np.ndarray  # [u; ub]
    P_rows: np.ndarray
    P_cols: np.ndarray
    A_rows: np.ndarray
    A_cols: np.ndarray

    @classmethod
    def of(cls, st: ProblemState) -> DenseCopies:
        """Dense copies plus the (row, col) of every stored entry, for updates."""
        def rows_cols(M: sp.csc_matrix) -> tuple[np.ndarray, np.ndarray]:
            return M.indices.copy(), np.repeat(np.arange(M.shape[1]), np.diff(M.indptr))
        (pr, pc), (ar, ac) = rows_cols(st.P), rows_cols(st.A)
        AI = np.vstack([st.A.toarray(), np.eye(st.n)])
        lo, hi = np.concatenate([st.l, st.lb]), np.concatenate([st.u, st.ub])
        return cls(st.P.toarray(), AI, AI[: st.m], lo, hi, pr, pc, ar, ac)

    def set_bounds(self, st: ProblemState) -> None:
        """Refresh the stacked bounds after an update of l, u, lb or ub."""
        m = st.m
        self.lo[:m], self.lo[m:] = st.l, st.lb
        self.hi[:m], self.hi[m:] = st.u, st.ub


DENSE_RESIDUAL_MAX_ENTRIES = 10_000
"""Problems with n*(n+m) up to this many entries keep dense copies for the residuals."""

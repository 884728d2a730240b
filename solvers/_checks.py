"""Residuals and the two-sided to one-sided constraint conversion, shared by all backends.

Kept free of backend imports; everything here is plain numpy / scipy.sparse and is
called on the hot path, so it avoids conversions and temporaries where it can.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


def primal_residual(
    A: sp.csc_matrix | np.ndarray,
    x: np.ndarray,
    l: np.ndarray,  # noqa: E741
    u: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
) -> float:
    """Inf-norm violation of ``l <= A x <= u`` and ``lb <= x <= ub`` (0 if feasible).

    ``A`` may be sparse or a dense copy (faster for small problems). Infinite bounds
    contribute nothing; a non-finite ``x`` gives ``nan``.
    """
    if not np.isfinite(x).all():
        return float("nan")
    res = max(float((x - ub).max(initial=0.0)), float((lb - x).max(initial=0.0)))
    if A.shape[0]:
        Ax = A @ x
        res = max(res, float((Ax - u).max()), float((l - Ax).max()))
    return res


def stacked_primal_residual(
    AI: np.ndarray, x: np.ndarray, lo: np.ndarray, hi: np.ndarray
) -> float:
    """:func:`primal_residual` with ``AI = [A; I]`` dense and stacked bounds (hot path).

    NaN propagates through the reductions, so a non-finite ``x`` gives ``nan``.
    """
    v = AI @ x
    over = float((v - hi).max(initial=0.0))
    under = float((lo - v).max(initial=0.0))
    if over != over or under != under:
        return float("nan")
    return max(over, under)


def dual_residual(
    P: sp.csc_matrix | np.ndarray,
    AT: sp.csr_matrix | np.ndarray,
    q: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    z_box: np.ndarray,
) -> float:
    """Inf-norm of the stationarity residual ``P x + q + A' y + z_box``."""
    r = P @ x
    r += q
    r += z_box
    if AT.shape[1]:
        r += AT @ y
    return float(np.abs(r).max(initial=0.0))


@dataclass(frozen=True)
class OneSidedSplit:
    """Row partition of ``l <= A x <= u`` for solvers taking ``G x <= h, A_eq x = b``.

    Attributes:
        eq: rows with ``l == u`` (finite), which become equality rows.
        up: other rows with a finite upper side, giving ``A[up] x <= u[up]``.
        lo: other rows with a finite lower side, giving ``-A[lo] x <= -l[lo]``.
        G rows are ordered ``up`` then ``lo``; rows with both sides infinite are dropped.
    """

    eq: np.ndarray
    up: np.ndarray
    lo: np.ndarray

    @classmethod
    def of(cls, l: np.ndarray, u: np.ndarray) -> OneSidedSplit:  # noqa: E741
        """Partition the rows of the bounds ``l`` / ``u``."""
        is_eq = (l == u) & np.isfinite(l)
        return cls(
            eq=np.flatnonzero(is_eq),
            up=np.flatnonzero(np.isfinite(u) & ~is_eq),
            lo=np.flatnonzero(np.isfinite(l) & ~is_eq),
        )

    def matrices(
        self,
        A: sp.csc_matrix,
        l: np.ndarray,  # noqa: E741
        u: np.ndarray,
    ) -> tuple[sp.csc_matrix | None, np.ndarray | None, sp.csc_matrix | None, np.ndarray | None]:
        """Return ``(G, h, A_eq, b)``; a block with no rows is ``(None, None)``."""
        G: sp.csc_matrix | None = None
        h: np.ndarray | None = None
        A_eq: sp.csc_matrix | None = None
        b: np.ndarray | None = None
        if self.up.size or self.lo.size:
            Ar = sp.csr_matrix(A)
            G = sp.vstack([Ar[self.up], -Ar[self.lo]], format="csc")
            h = np.concatenate([u[self.up], -l[self.lo]])
        if self.eq.size:
            A_eq = sp.csc_matrix(sp.csr_matrix(A)[self.eq])
            b = l[self.eq].copy()
        return G, h, A_eq, b

    def two_sided_duals(self, m: int, y_eq: np.ndarray | None, z: np.ndarray | None) -> np.ndarray:
        """Map one-sided duals (``y_eq`` for ``A_eq``, ``z >= 0`` for ``G``) to ``y`` (m,).

        OSQP convention: an active upper side gives ``y > 0``, an active lower side
        ``y < 0``; with it ``P x + q + A' y + z_box = 0`` at an optimum.
        """
        y = np.zeros(m)
        if self.eq.size and y_eq is not None:
            y[self.eq] = y_eq
        nu = self.up.size
        if z is not None and (nu or self.lo.size):
            y[self.up] += z[:nu]
            y[self.lo] -= z[nu : nu + self.lo.size]
        return y

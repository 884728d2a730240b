"""The quadratic program every backend solves: :class:`QPProblem`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from solvers._validation import (
    as_vector,
    canonical_csc,
    check_bound_pair,
    check_finite,
    check_symmetric,
)


@dataclass(frozen=True)
class QPProblem:
    """minimise 0.5 x'Px + q'x  subject to  l <= A x <= u,  lb <= x <= ub.

    Attributes:
        P: (n, n) symmetric positive semi-definite cost matrix in FULL symmetric
            storage (both triangles), not just the upper triangle.
        q: (n,) linear cost, finite.
        A: (m, n) constraint matrix; ``m`` may be 0.
        l: (m,) lower constraint bounds; entries may be ``-inf``.
        u: (m,) upper constraint bounds; entries may be ``+inf``. ``l[i] == u[i]``
            makes row ``i`` an equality.
        lb: (n,) lower variable bounds; entries may be ``-inf``.
        ub: (n,) upper variable bounds; entries may be ``+inf``.

    ``__post_init__`` validates shapes and values (NaN anywhere, or ``l > u``, raises
    :class:`ValueError` naming the field and index) and canonicalises ``P`` and ``A``
    to float64 csc matrices with sorted, summed indices and stores copies of every
    vector, so the instance does not alias the caller's arrays. The order of
    ``P.data`` / ``A.data`` after canonicalisation is the order expected by
    ``QPSolver.update(P_data=..., A_data=...)``.
    """

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    l: np.ndarray  # noqa: E741 - the standard QP name
    u: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    def __post_init__(self) -> None:
        """Validate and canonicalise every field (see the class docstring)."""
        q = as_vector(self.q, "q", _length(self.q, "q"))
        n = q.shape[0]
        P = canonical_csc(self.P, "P", (n, n))
        check_symmetric(P)
        m = _rows(self.A, "A")
        A = canonical_csc(self.A, "A", (m, n))
        check_finite(q, "q")
        l = as_vector(self.l, "l", m)  # noqa: E741 - the standard QP name
        u = as_vector(self.u, "u", m)
        check_bound_pair(l, u, "l", "u")
        lb = as_vector(self.lb, "lb", n)
        ub = as_vector(self.ub, "ub", n)
        check_bound_pair(lb, ub, "lb", "ub")
        for name, value in (("P", P), ("q", q), ("A", A), ("l", l), ("u", u),
                            ("lb", lb), ("ub", ub)):
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return int(self.q.shape[0])

    @property
    def m(self) -> int:
        """Number of linear constraint rows (not counting the box bounds)."""
        return int(self.A.shape[0])

    @classmethod
    def build(
        cls,
        P: Any,
        q: Any,
        A: Any = None,
        l: Any = None,  # noqa: E741
        u: Any = None,
        lb: Any = None,
        ub: Any = None,
    ) -> QPProblem:
        """Convenience constructor: missing constraints become empty / infinite.

        ``A=None`` means no linear rows; a missing ``l`` / ``u`` / ``lb`` / ``ub``
        means that side is unbounded.
        """
        q_arr = np.asarray(q, dtype=np.float64)
        n = int(q_arr.shape[0]) if q_arr.ndim == 1 else -1
        A_mat = sp.csc_matrix((0, max(n, 0))) if A is None else A
        m = _rows(A_mat, "A")
        return cls(
            P=P,
            q=q_arr,
            A=A_mat,
            l=np.full(m, -np.inf) if l is None else l,
            u=np.full(m, np.inf) if u is None else u,
            lb=np.full(n, -np.inf) if lb is None else lb,
            ub=np.full(n, np.inf) if ub is None else ub,
        )


def _length(value: object, name: str) -> int:
    """Length of a would-be vector, or a ``ValueError`` naming ``name``."""
    arr = np.asarray(value)
    if arr.ndim != 1:
        raise ValueError(f"{name}: expected a 1-D vector, got shape {arr.shape}")
    return int(arr.shape[0])


def _rows(mat: object, name: str) -> int:
    """Row count of a would-be matrix, or a ``ValueError`` naming ``name``."""
    shape = getattr(mat, "shape", None)
    if shape is None:
        shape = np.asarray(mat).shape
    if len(shape) != 2:
        raise ValueError(f"{name}: expected a 2-D matrix, got shape {tuple(shape)}")
    return int(shape[0])

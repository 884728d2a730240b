"""Input validation shared by :class:`~solvers.QPProblem` and :meth:`~solvers.QPSolver.update`.

Every check raises :class:`ValueError` naming the offending field and index, so a
bad value coming out of a controller can be traced back to where it was produced.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp


def as_vector(value: Any, name: str, size: int) -> np.ndarray:
    """Return ``value`` as a fresh float64 vector of length ``size``.

    Raises:
        ValueError: if ``value`` cannot be read as a 1-D float vector of length ``size``.
    """
    try:
        arr = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: cannot be converted to a float vector ({exc})") from exc
    if arr.ndim != 1 or arr.shape[0] != size:
        raise ValueError(f"{name}: expected shape ({size},), got {arr.shape}")
    return arr


def check_no_nan(arr: np.ndarray, name: str) -> None:
    """Raise ``ValueError`` naming the first NaN entry of ``arr``."""
    if not np.isnan(arr).any():
        return
    bad = np.flatnonzero(np.isnan(arr))
    if bad.size:
        raise ValueError(f"{name}[{int(bad[0])}] is NaN ({bad.size} NaN entries in total)")


def check_finite(arr: np.ndarray, name: str) -> None:
    """Raise ``ValueError`` naming the first NaN or infinite entry of ``arr``."""
    if np.isfinite(arr).all():
        return
    check_no_nan(arr, name)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name}[{int(bad[0])}] = {arr[bad[0]]} is not finite")


def check_bound_pair(lo: np.ndarray, hi: np.ndarray, lo_name: str, hi_name: str) -> None:
    """Validate a pair of bounds ``lo <= . <= hi``.

    ``lo`` may hold ``-inf`` and ``hi`` may hold ``+inf``; NaN anywhere, ``lo = +inf``,
    ``hi = -inf`` or ``lo > hi`` raise ``ValueError`` naming the row.
    """
    if (lo <= hi).all() and (lo < np.inf).all() and (hi > -np.inf).all():
        return  # fast path (NaN fails the first test)
    check_no_nan(lo, lo_name)
    check_no_nan(hi, hi_name)
    bad = np.flatnonzero(lo == np.inf)
    if bad.size:
        raise ValueError(f"{lo_name}[{int(bad[0])}] is +inf (a lower bound may only be -inf)")
    bad = np.flatnonzero(hi == -np.inf)
    if bad.size:
        raise ValueError(f"{hi_name}[{int(bad[0])}] is -inf (an upper bound may only be +inf)")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{lo_name}[{i}] = {float(lo[i])!r} > {hi_name}[{i}] = {float(hi[i])!r} "
            f"(row {i} is empty)"
        )


def canonical_csc(mat: Any, name: str, shape: tuple[int, int]) -> sp.csc_matrix:
    """Return ``mat`` as a float64 csc matrix with sorted, summed indices (a copy).

    Raises:
        ValueError: on a wrong shape or a NaN / infinite stored value.
    """
    if sp.issparse(mat):
        out = sp.csc_matrix(mat, dtype=np.float64, copy=True)
    else:
        dense = np.asarray(mat, dtype=np.float64)
        if dense.ndim != 2:
            raise ValueError(f"{name}: expected a 2-D matrix, got shape {dense.shape}")
        out = sp.csc_matrix(dense)
    if out.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {out.shape}")
    out.sum_duplicates()
    out.sort_indices()
    check_matrix_data(out, out.data, name)
    return out


def check_matrix_data(mat: sp.csc_matrix, data: np.ndarray, name: str) -> None:
    """Check stored values ``data`` (in ``mat``'s storage order) are finite.

    The error names the data index and the (row, column) it sits at.
    """
    if np.isfinite(data).all():
        return
    bad = np.flatnonzero(~np.isfinite(data))
    if bad.size:
        k = int(bad[0])
        col = int(np.searchsorted(mat.indptr, k, side="right") - 1)
        row = int(mat.indices[k])
        kind = "NaN" if np.isnan(data[k]) else "not finite"
        raise ValueError(f"{name}[{k}] (entry ({row}, {col})) is {kind}")


def check_symmetric(P: sp.csc_matrix, name: str = "P", tol: float = 1e-9) -> None:
    """Require ``P`` to be stored as a full symmetric matrix (not one triangle)."""
    diff = abs(P - P.T)
    if diff.nnz and diff.max() > tol * max(1.0, float(abs(P).max())):
        coo = sp.coo_matrix(diff)
        k = int(np.argmax(coo.data))
        raise ValueError(
            f"{name} is not symmetric: entry ({int(coo.row[k])}, {int(coo.col[k])}) differs "
            f"from its transpose by {coo.data[k]:.3g}; give the FULL symmetric matrix, "
            "not a triangle"
        )

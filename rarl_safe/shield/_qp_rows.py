"""Row bookkeeping of the joint QP: which rows go to the solver, which vehicles a broken
row drags into the fallback."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield import barrier

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def tightest_rows(
    col: NDArray[np.int64], leader: NDArray[np.int64], kappa: FloatArray, bound: FloatArray
) -> BoolArray:
    """Rows to send to the QP: of rows with the same variables and coefficients (two
    relations between the same vehicles, or several obstacles ahead of one), only the
    tightest; it implies the others. Such parallel rows were measured to stall OSQP at its
    iteration limit (a one-variable QP with two of them); the final check uses every row."""
    order = np.lexsort((bound, kappa, leader, col))
    c, ld, k = col[order], leader[order], kappa[order]
    first = np.ones(order.size, dtype=bool)
    first[1:] = (c[1:] != c[:-1]) | (ld[1:] != ld[:-1]) | (k[1:] != k[:-1])
    keep = np.zeros(order.size, dtype=bool)
    keep[order[first]] = True
    return keep


def connected_to(broken: BoolArray, rows: barrier.Rows, n: int) -> BoolArray:
    """Vehicles connected (through jointly decided rows) to a broken row."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    coupled = rows.leader >= 0
    graph = coo_matrix(
        (np.ones(int(coupled.sum())), (rows.follower[coupled], rows.leader[coupled])),
        shape=(n, n),
    )
    _, labels = connected_components(graph, directed=False)
    return np.isin(labels, np.unique(labels[rows.follower[broken]]))

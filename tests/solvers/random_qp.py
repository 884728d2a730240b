"""Random QP generators for the solver conformance tests (no global randomness)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from solvers import QPProblem


def random_feasible_qp(
    rng: np.random.Generator,
    n: int,
    m_ineq: int,
    m_eq: int,
    *,
    density: float = 0.4,
    inf_fraction: float = 0.3,
) -> QPProblem:
    """See :func:`random_feasible_qp_with_point`; returns only the problem."""
    return random_feasible_qp_with_point(rng, n, m_ineq, m_eq, density=density,
                                         inf_fraction=inf_fraction)[0]


def random_feasible_qp_with_point(
    rng: np.random.Generator,
    n: int,
    m_ineq: int,
    m_eq: int,
    *,
    density: float = 0.4,
    inf_fraction: float = 0.3,
) -> tuple[QPProblem, np.ndarray]:
    """A strictly convex QP that is feasible by construction.

    ``P = B B' + 0.5 I`` (symmetrised exactly); ``A`` is sparse random; a point ``x0``
    satisfies every constraint. Inequality rows get random slack on each side, with a
    fraction of sides (and of box sides) set infinite, and a few rows free on both sides.
    ``q`` is large enough that many constraints end up active. Returns the problem
    and the feasible point ``x0``.
    """
    B = sp.random(n, n, density=density, random_state=rng, format="csc")
    P = B @ B.T + 0.5 * sp.eye(n, format="csc")
    P = sp.csc_matrix(0.5 * (P + P.T))
    m = m_ineq + m_eq
    A = sp.random(m, n, density=density, random_state=rng, format="csr")
    A = sp.csr_matrix(A + sp.csr_matrix((np.ones(m), (np.arange(m), rng.integers(0, n, m))),
                                        shape=(m, n)))  # no empty rows
    x0 = rng.normal(size=n)
    r = A @ x0
    l = r - rng.uniform(0.0, 1.0, m)  # noqa: E741
    u = r + rng.uniform(0.0, 1.0, m)
    l[rng.random(m) < inf_fraction] = -np.inf
    u[rng.random(m) < inf_fraction] = np.inf
    l[m_ineq:] = u[m_ineq:] = r[m_ineq:]  # equality rows
    lb = x0 - rng.uniform(0.0, 1.0, n)
    ub = x0 + rng.uniform(0.0, 1.0, n)
    lb[rng.random(n) < inf_fraction] = -np.inf
    ub[rng.random(n) < inf_fraction] = np.inf
    q = 3.0 * rng.normal(size=n)
    return QPProblem(P=P, q=q, A=sp.csc_matrix(A), l=l, u=u, lb=lb, ub=ub), x0


def infeasible_qps(rng: np.random.Generator, n: int = 6) -> dict[str, QPProblem]:
    """Primal infeasible QPs of different kinds, keyed by a short description."""
    P = sp.csc_matrix(np.eye(n))
    q = rng.normal(size=n)
    row = np.zeros((1, n))
    row[0, :3] = 1.0
    inf_n = np.full(n, np.inf)
    two = sp.csc_matrix(np.vstack([row, row]))
    return {
        "conflicting_inequalities": QPProblem(
            P, q, two, np.array([1.0, -np.inf]), np.array([np.inf, -1.0]), -inf_n, inf_n),
        "conflicting_equalities": QPProblem(
            P, q, two, np.array([1.0, 2.0]), np.array([1.0, 2.0]), -inf_n, inf_n),
        "row_vs_box": QPProblem(
            P, q, sp.csc_matrix(row), np.array([-np.inf]), np.array([-1.0]),
            np.zeros(n), inf_n),
    }

"""Quadratic-programming layer with interchangeable, checked backends.

    >>> from solvers import QPProblem, make_solver
    >>> solver = make_solver("osqp")
    >>> solver.setup(problem)          # fixes the sparsity of P and A
    >>> solver.update(q=new_q)         # at control rate
    >>> sol = solver.solve()           # sol.x is None unless sol.status is SOLVED

Importing this package imports no solver library; see :mod:`solvers.registry` and
``docs/solvers.md``.
"""

from solvers.base import QPSolver
from solvers.problem import QPProblem
from solvers.registry import (
    BackendInfo,
    BackendUnavailableError,
    available_backends,
    known_backends,
    make_solver,
)
from solvers.solution import Solution, SolveStatus

__all__ = [
    "BackendInfo",
    "BackendUnavailableError",
    "QPProblem",
    "QPSolver",
    "Solution",
    "SolveStatus",
    "available_backends",
    "known_backends",
    "make_solver",
]

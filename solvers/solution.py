"""Solver outcome types: :class:`SolveStatus` and :class:`Solution`."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np


class SolveStatus(enum.Enum):
    """Outcome of one solve, normalised across backends."""

    SOLVED = "solved"
    """The backend reported an optimum and our own constraint check passed."""
    INFEASIBLE = "infeasible"
    """The backend certified primal infeasibility (no x satisfies the constraints)."""
    DUAL_INFEASIBLE = "dual_infeasible"
    """The backend certified dual infeasibility (the objective is unbounded below)."""
    MAX_ITER = "max_iter"
    """The iteration (or time) limit was reached before convergence."""
    INACCURATE = "inaccurate"
    """The backend said solved or near-solved, but it did not meet its own tolerances
    or our own residual check failed; ``Solution.message`` says which."""
    FAILED = "failed"
    """Anything else: numerical failure, an unmapped backend status, an exception."""


@dataclass(frozen=True)
class Solution:
    """Result of :meth:`solvers.QPSolver.solve`.

    Attributes:
        x: primal solution; ``None`` unless ``status`` is SOLVED (never a silent x).
        y: (m,) duals of ``l <= Ax <= u`` in the OSQP sign convention (``y > 0``:
            upper side active, ``y < 0``: lower side active); ``None`` unless SOLVED.
        z_box: (n,) duals of ``lb <= x <= ub``, same convention; ``None`` unless SOLVED.
        status: normalised outcome.
        iterations: iterations reported by the backend (0 when it reports none).
        solve_time_s: wall time (``time.perf_counter``) of the backend's solve call.
        primal_residual: our inf-norm violation of ``l <= Ax <= u`` and
            ``lb <= x <= ub`` at the backend's primal point (nan if it gave none).
        dual_residual: our inf-norm of ``Px + q + A'y + z_box`` (nan if no duals).
        backend: registry name of the backend that produced this.
        message: human-readable detail (backend status text, failed checks).
    """

    x: np.ndarray | None
    y: np.ndarray | None
    z_box: np.ndarray | None
    status: SolveStatus
    iterations: int
    solve_time_s: float
    primal_residual: float
    dual_residual: float
    backend: str
    message: str = ""

    @property
    def solved(self) -> bool:
        """True when ``status`` is SOLVED (and hence ``x`` is not ``None``)."""
        return self.status is SolveStatus.SOLVED

"""Clarabel (interior point) through qpsolvers.

Defaults: Clarabel's feasibility tolerance tightened from 1e-8 to 1e-11 and its gap
tolerances to 1e-12: at 1e-9, x was still up to 1e-5 from the optimum on random
20-variable QPs (an interior point method's x error scales like the square root of its
duality gap), and on the shield's degenerate QPs (optimum exactly on a bound) 1e-11
left 1e-5; at 1e-13 it no longer converges (reports almost-solved).
Clarabel reports primal / dual infeasibility, which are mapped to INFEASIBLE /
DUAL_INFEASIBLE. It ignores warm starts. qpsolvers does not expose its iteration count.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, ClassVar

import clarabel

from solvers.backends._qpsolvers_common import QpsolversSolver, status_by_name
from solvers.solution import SolveStatus

_STATUS = {
    "Solved": SolveStatus.SOLVED,
    "AlmostSolved": SolveStatus.INACCURATE,
    "PrimalInfeasible": SolveStatus.INFEASIBLE,
    "AlmostPrimalInfeasible": SolveStatus.INFEASIBLE,
    "DualInfeasible": SolveStatus.DUAL_INFEASIBLE,
    "AlmostDualInfeasible": SolveStatus.DUAL_INFEASIBLE,
    "MaxIterations": SolveStatus.MAX_ITER,
    "MaxTime": SolveStatus.MAX_ITER,
}


class ClarabelSolver(QpsolversSolver):
    """Clarabel via ``qpsolvers.solve_problem(..., solver="clarabel")``."""

    name: ClassVar[str] = "clarabel"
    solver_name: ClassVar[str] = "clarabel"
    default_settings: ClassVar[dict[str, Any]] = {
        "tol_gap_abs": 1e-12,
        "tol_gap_rel": 1e-12,
        "tol_feas": 1e-11,
    }

    def _allowed_settings(self) -> Iterable[str]:
        """Fields of ``clarabel.DefaultSettings``."""
        return [k for k in dir(clarabel.DefaultSettings()) if not k.startswith("_")
                and k != "default"]

    def _map_status(self, sol: Any) -> tuple[SolveStatus, int, str]:
        """Map ``extras["status"]`` (a ``clarabel.SolverStatus``).

        With no constraints at all qpsolvers bypasses Clarabel (it solves ``P x = -q``
        with SciPy's LSQR) and gives no status; then only ``found`` is available.
        """
        status = sol.extras.get("status")
        if status is None:
            found = bool(sol.found)
            return (SolveStatus.SOLVED if found else SolveStatus.FAILED, 0,
                    f"unconstrained, solved by qpsolvers' LSQR fallback (found={found})")
        return status_by_name(status, _STATUS), 0, str(status)

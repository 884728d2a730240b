"""ProxQP (proximal augmented Lagrangian, from proxsuite) through qpsolvers.

Defaults: ``eps_abs = 1e-9`` (ProxQP's default 1e-3 reports success off the optimum)
and ``eps_rel = 0``, plus the duality-gap test (``check_duality_gap``, absolute 1e-9):
without it ProxQP stopped on points that satisfy stationarity and feasibility but not
complementarity (measured: x = 0.99997 against a bound at 1 with multiplier 2, an
error of 2.6e-5 in x, reported as solved). ProxQP reports primal / dual
infeasibility; a "closest primal feasible" answer (only with
``primal_infeasibility_solving``) is mapped to INFEASIBLE.
Known problem: ProxQP 0.8 reports about 2% of small random *feasible* QPs as primal
infeasible (4 of 200 5-variable QPs; sparse and dense backends alike, for any eps_abs
from 1e-5 to 1e-9; its infeasibility tolerance is not settable through qpsolvers).
That is never unsafe (no x is returned) but it is a spurious failure.
Warm start: the previous primal solution is passed as ``initvals``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, ClassVar

import proxsuite  # noqa: F401 - imported so a broken install fails at construction

from solvers.backends._qpsolvers_common import QpsolversSolver, status_by_name
from solvers.solution import SolveStatus

_STATUS = {
    "PROXQP_SOLVED": SolveStatus.SOLVED,
    "PROXQP_MAX_ITER_REACHED": SolveStatus.MAX_ITER,
    "PROXQP_PRIMAL_INFEASIBLE": SolveStatus.INFEASIBLE,
    "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE": SolveStatus.INFEASIBLE,
    "PROXQP_DUAL_INFEASIBLE": SolveStatus.DUAL_INFEASIBLE,
}
# Keyword settings of proxsuite.proxqp.{dense,sparse}.solve (besides the data and x/y/z).
_SETTINGS = (
    "eps_abs", "eps_rel", "rho", "mu_eq", "mu_in", "verbose", "compute_preconditioner",
    "compute_timings", "max_iter", "initial_guess", "sparse_backend", "check_duality_gap",
    "eps_duality_gap_abs", "eps_duality_gap_rel", "primal_infeasibility_solving",
    "default_H_eigenvalue_estimate", "backend",
)


class ProxQPSolver(QpsolversSolver):
    """ProxQP via ``qpsolvers.solve_problem(..., solver="proxqp")``."""

    name: ClassVar[str] = "proxqp"
    solver_name: ClassVar[str] = "proxqp"
    uses_initvals: ClassVar[bool] = True
    default_settings: ClassVar[dict[str, Any]] = {
        "eps_abs": 1e-9,
        "eps_rel": 0.0,
        "check_duality_gap": True,
        "eps_duality_gap_abs": 1e-9,
        "eps_duality_gap_rel": 0.0,
    }

    def _allowed_settings(self) -> Iterable[str]:
        """The keyword settings of proxsuite's ``solve`` functions."""
        return _SETTINGS

    def _map_status(self, sol: Any) -> tuple[SolveStatus, int, str]:
        """Map ``extras["info"].status`` (a ``proxqp.QPSolverOutput``)."""
        info = sol.extras.get("info")
        status = getattr(info, "status", None)
        return status_by_name(status, _STATUS), int(getattr(info, "iter", 0)), str(status)

"""PIQP (proximal interior point) through qpsolvers.

Defaults: eps_abs 1e-12, eps_rel 1e-12. PIQP's own (1e-8, 1e-9) meet the shared 1e-6
feasibility check but left x up to 3.4e-5 from the optimum on random 30-variable QPs
(an interior point method's x error scales like the square root of its gap); at
1e-10 / 1e-10 still 2.2e-5, at 1e-12 / 1e-12 2e-10, for 1-3 more iterations.
On QPs whose unconstrained optimum sits exactly on a bound (no strict complementarity:
the shield's QP without speed-up, whose upper bound is the proposal) PIQP's default
duality-gap test (1e-8) stopped 3e-4 from the optimum with eps_abs 1e-12; the gap
tolerances 1e-14 bring it to 2e-6.
PIQP reports primal / dual infeasibility. It ignores warm starts.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, ClassVar

import piqp

from solvers.backends._qpsolvers_common import QpsolversSolver, status_by_name
from solvers.solution import SolveStatus

_STATUS = {
    "PIQP_SOLVED": SolveStatus.SOLVED,
    "PIQP_PRIMAL_INFEASIBLE": SolveStatus.INFEASIBLE,
    "PIQP_DUAL_INFEASIBLE": SolveStatus.DUAL_INFEASIBLE,
    "PIQP_MAX_ITER_REACHED": SolveStatus.MAX_ITER,
}


class PIQPSolver(QpsolversSolver):
    """PIQP via ``qpsolvers.solve_problem(..., solver="piqp")``."""

    name: ClassVar[str] = "piqp"
    solver_name: ClassVar[str] = "piqp"
    default_settings: ClassVar[dict[str, Any]] = {
        "eps_abs": 1e-12,
        "eps_rel": 1e-12,
        "eps_duality_gap_abs": 1e-14,
        "eps_duality_gap_rel": 1e-14,
    }

    def _allowed_settings(self) -> Iterable[str]:
        """Fields of PIQP's settings object, plus qpsolvers' ``backend`` / ``verbose``."""
        names = [k for k in dir(piqp.SparseSolver().settings) if not k.startswith("_")]
        return [*names, "backend"]

    def _map_status(self, sol: Any) -> tuple[SolveStatus, int, str]:
        """Map ``extras["info"].status`` (a ``piqp.Status``)."""
        info = sol.extras.get("info")
        status = getattr(info, "status", None)
        return status_by_name(status, _STATUS), int(getattr(info, "iter", 0)), str(status)

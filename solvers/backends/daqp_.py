"""DAQP (dual active set, dense) through qpsolvers.

Defaults: DAQP's own. Caveats: qpsolvers converts the problem to dense matrices and
does not expose DAQP's exit flag, so an infeasible problem is reported as FAILED
(never SOLVED), not INFEASIBLE, and the iteration count is unknown (0). DAQP's own
``primal_tol`` setting cannot be set here, because ``primal_tol`` is the shared
acceptance tolerance. Warm start: the previous primal solution is passed as ``initvals``.
DAQP needs a positive definite P (it regularises a singular one itself).
"""

from __future__ import annotations

import inspect
from collections.abc import Iterable
from typing import Any, ClassVar

import daqp

from solvers.backends._qpsolvers_common import QpsolversSolver
from solvers.solution import SolveStatus

_NOT_SETTINGS = {"H", "f", "A", "bupper", "blower", "sense", "break_points", "is_avi",
                 "primal_start", "dual_start", "primal_tol"}


class DAQPSolver(QpsolversSolver):
    """DAQP via ``qpsolvers.solve_problem(..., solver="daqp")``."""

    name: ClassVar[str] = "daqp"
    solver_name: ClassVar[str] = "daqp"
    uses_initvals: ClassVar[bool] = True
    default_settings: ClassVar[dict[str, Any]] = {}

    def _allowed_settings(self) -> Iterable[str]:
        """The keyword settings of ``daqp.solve`` (except ``primal_tol``)."""
        params = inspect.signature(daqp.solve).parameters
        return [k for k in params if k not in _NOT_SETTINGS]

    def _map_status(self, sol: Any) -> tuple[SolveStatus, int, str]:
        """qpsolvers only says whether DAQP found a solution."""
        if sol.found:
            return SolveStatus.SOLVED, 0, "found"
        return SolveStatus.FAILED, 0, "no solution found (exit flag not exposed by qpsolvers)"

"""Shared base for the backends reached through qpsolvers (clarabel, piqp, proxqp, daqp).

qpsolvers takes ``G x <= h, A_eq x = b, lb <= x <= ub``; the two-sided rows are split
with :class:`solvers._checks.OneSidedSplit` (rows with ``l == u`` become equalities,
infinite sides are dropped) and the one-sided duals mapped back to OSQP's convention.
qpsolvers has no persistent workspace, so ``solve`` rebuilds the qpsolvers problem;
the split and the ``G`` / ``A_eq`` matrices are cached until ``l``, ``u`` or ``A_data``
change. Each subclass maps its solver's own status to :class:`SolveStatus`.
"""

from __future__ import annotations

import abc
import time
import warnings
from typing import Any, ClassVar

import numpy as np
import qpsolvers

from solvers._checks import OneSidedSplit
from solvers.base import QPSolver, RawResult, WarmPoint
from solvers.solution import SolveStatus


class QpsolversSolver(QPSolver):
    """Base class of the qpsolvers-backed backends.

    Subclasses set ``solver_name`` (the qpsolvers name), ``default_settings`` and
    implement ``_allowed_settings`` and ``_map_status``.
    """

    solver_name: ClassVar[str] = ""
    uses_initvals: ClassVar[bool] = False
    """Whether the solver uses qpsolvers' ``initvals`` (primal warm start)."""

    def _setup_backend(self) -> None:
        """Nothing persistent besides the cached constraint split."""
        self._cache: tuple[OneSidedSplit, Any, Any] | None = None

    def _update_backend(self, changed: frozenset[str]) -> None:
        """Drop the cached split / matrices when the rows or their values change."""
        if changed & {"l", "u", "A_data"}:
            self._cache = None

    def _constraints(self) -> tuple[OneSidedSplit, Any, Any, Any, Any]:
        """Return ``(split, G, h, A_eq, b)`` for the current problem."""
        st = self.state
        if self._cache is None:
            split = OneSidedSplit.of(st.l, st.u)
            G, _, A_eq, _ = split.matrices(st.A, st.l, st.u)
            self._cache = (split, G, A_eq)
        split, G, A_eq = self._cache
        h = np.concatenate([st.u[split.up], -st.l[split.lo]]) if G is not None else None
        b = st.l[split.eq].copy() if A_eq is not None else None
        return split, G, h, A_eq, b

    def _solve_backend(self, warm: WarmPoint | None) -> RawResult:
        """Build the qpsolvers problem, solve it, map status and duals back."""
        st = self.state
        split, G, h, A_eq, b = self._constraints()
        has_box = bool(np.isfinite(st.lb).any() or np.isfinite(st.ub).any())
        lb, ub = (st.lb, st.ub) if has_box else (None, None)
        P: Any = st.P
        if self.settings.get("backend") == "dense":  # qpsolvers picks by matrix type
            P, G, A_eq = (None if M is None else M.toarray() for M in (st.P, G, A_eq))
        problem = qpsolvers.Problem(P, st.q, G, h, A_eq, b, lb, ub)
        # A copy: the warm point is read-only and some bindings (DAQP) need a writable buffer.
        initvals = warm[0].copy() if (warm is not None and self.uses_initvals) else None
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # status warnings become our message
                sol = qpsolvers.solve_problem(
                    problem, solver=self.solver_name, initvals=initvals, **self.settings
                )
        except Exception as exc:  # a backend exception is a FAILED solve, not a crash
            return RawResult(SolveStatus.FAILED, None, None, None, 0,
                             time.perf_counter() - t0,
                             f"{self.solver_name} raised {type(exc).__name__}: {exc}")
        elapsed = time.perf_counter() - t0
        status, iterations, message = self._map_status(sol)
        x = _vector_or_none(sol.x, st.n)
        y: np.ndarray | None = None
        z_box: np.ndarray | None = None
        if x is not None:
            y_eq = _vector_or_none(sol.y, split.eq.size)
            z = _vector_or_none(sol.z, split.up.size + split.lo.size)
            if (split.eq.size and y_eq is None) or (G is not None and z is None):
                y = None
            else:
                y = split.two_sided_duals(st.m, y_eq, z)
            z_box = _vector_or_none(sol.z_box, st.n) if has_box else np.zeros(st.n)
        return RawResult(status, x, y, z_box, iterations, elapsed,
                         f"{self.solver_name}: {message}")

    @abc.abstractmethod
    def _map_status(self, sol: Any) -> tuple[SolveStatus, int, str]:
        """Return (status, iterations, status text) from a ``qpsolvers.Solution``."""


def _vector_or_none(value: Any, size: int) -> np.ndarray | None:
    """``value`` as a fresh float vector of length ``size``, or None if it is not one."""
    if value is None:
        return None
    arr = np.array(value, dtype=np.float64).reshape(-1)
    return arr if arr.shape[0] == size else None


def status_by_name(status: Any, table: dict[str, SolveStatus]) -> SolveStatus:
    """Look up a solver status (an enum, int-like or string) by the end of its name."""
    text = str(getattr(status, "name", status)).rsplit(".", 1)[-1]
    return table.get(text, SolveStatus.FAILED)

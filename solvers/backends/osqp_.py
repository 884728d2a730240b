"""OSQP 1.x backend, called directly with a persistent workspace (the hot-path backend).

OSQP has no separate variable bounds, so the workspace holds the stacked constraint
matrix ``[A; I]`` with bounds ``[l; lb] <= [A; I] x <= [u; ub]``, and ``P`` as its upper
triangle. Index maps computed once in ``setup`` turn ``P_data`` / ``A_data`` updates into
OSQP's ``Px`` / ``Ax`` arrays without rebuilding anything; ``solve`` does no scipy
conversion.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any, ClassVar

import numpy as np
import osqp
import scipy.sparse as sp

from solvers._checks import primal_residual
from solvers.base import QPSolver, RawResult, WarmPoint
from solvers.solution import SolveStatus

_STATUS = {
    "OSQP_SOLVED": SolveStatus.SOLVED,
    "OSQP_SOLVED_INACCURATE": SolveStatus.INACCURATE,
    "OSQP_PRIMAL_INFEASIBLE": SolveStatus.INFEASIBLE,
    "OSQP_PRIMAL_INFEASIBLE_INACCURATE": SolveStatus.INFEASIBLE,
    "OSQP_DUAL_INFEASIBLE": SolveStatus.DUAL_INFEASIBLE,
    "OSQP_DUAL_INFEASIBLE_INACCURATE": SolveStatus.DUAL_INFEASIBLE,
    "OSQP_MAX_ITER_REACHED": SolveStatus.MAX_ITER,
    "OSQP_TIME_LIMIT_REACHED": SolveStatus.MAX_ITER,
}
_STATUS_BY_VALUE: dict[int, SolveStatus] = {
    int(getattr(osqp.SolverStatus, key)): value for key, value in _STATUS.items()
}
# Settings handled by the python wrapper rather than stored in OSQPSettings.
_WRAPPER_SETTINGS = ("solver_type", "cg_preconditioner", "algebra")
# Ours: refine an interior optimum, which OSQP does not polish (see OSQPSolver).
_RETRY_ITER_FACTOR = 5  # the retry may run this many times OSQP's max_iter
_OWN_SETTINGS = ("refine_interior", "retry_tighter")
_RETRY_FACTOR = 1e-2
_POLISH_NO_ACTIVE_SET = 2


class OSQPSolver(QPSolver):
    """OSQP with a persistent workspace.

    Defaults ``eps_abs = eps_rel = 1e-6`` and polishing on: with OSQP's own defaults
    (1e-3, no polishing) constraint violations of 7e-3 were measured, far above the
    1e-6 acceptance check; 1e-5 with polishing is enough for feasibility, but where
    polishing fails (degenerate active sets, common in the shield's QP) it left x 2e-5
    from the optimum, and 1e-6 brings that to 3e-6 for about 10 % more iterations.
    ``verbose`` is off. Any other OSQPSettings field may be set.

    When no constraint is active at the optimum OSQP skips polishing ("Polishing not
    needed", printed even with ``verbose`` off) and x is only eps-accurate (errors of
    ~1e-5 measured). With ``refine_interior`` (default True) the backend then applies a
    few steps of iterative refinement on ``P x = -q`` with a cached sparse LU of
    ``P + delta I``, keeping the refined point only if it is no less feasible.

    When polishing fails (1 in ~120 random QPs, and often on the shield's degenerate
    QPs, where the ADMM point was up to 3e-5 off the constraints or 2e-5 off the
    optimum) or OSQP stops "solved inaccurate", ``retry_tighter`` (default True)
    continues from the current iterate once with eps_abs / eps_rel divided by 100 and
    five times the iteration limit, then restores them; iterations and time of both
    runs are reported together.
    """

    name: ClassVar[str] = "osqp"
    default_settings: ClassVar[dict[str, Any]] = {
        "eps_abs": 1e-6,
        "eps_rel": 1e-6,
        "polishing": True,
        "verbose": False,
        "warm_starting": True,
        "refine_interior": True,
        "retry_tighter": True,
    }

    def _allowed_settings(self) -> Iterable[str]:
        """OSQPSettings fields plus the wrapper-level ``solver_type`` / ``algebra``."""
        fields = [k for k in vars(osqp.OSQP().ext.OSQPSettings) if not k.startswith("_")]
        return [*fields, *_WRAPPER_SETTINGS, *_OWN_SETTINGS]

    def _setup_backend(self) -> None:
        """Build the OSQP workspace and the index maps for matrix updates."""
        st = self.state
        n, m = st.n, st.m
        P, A = st.P, st.A
        # Upper triangle of P, kept in P's (sorted csc) order.
        p_cols = np.repeat(np.arange(n), np.diff(P.indptr))
        keep = P.indices <= p_cols
        self._p_src = np.flatnonzero(keep)
        p_indptr = np.concatenate([[0], np.cumsum(np.bincount(p_cols[keep], minlength=n))])
        # [A; I]: column j holds A's column j entries, then the identity entry at row m + j.
        a_cols = np.repeat(np.arange(n), np.diff(A.indptr))
        self._a_pos = np.arange(A.nnz) + a_cols
        id_pos = A.indptr[1:] + np.arange(n)
        self._Ax = np.ones(A.nnz + n)
        self._Ax[self._a_pos] = A.data
        s_indices = np.empty(A.nnz + n, dtype=A.indices.dtype)
        s_indices[self._a_pos] = A.indices
        s_indices[id_pos] = m + np.arange(n)
        s_indptr = A.indptr + np.arange(n + 1)
        P_triu = sp.csc_matrix((P.data[self._p_src], P.indices[keep], p_indptr), shape=(n, n))
        A_stack = sp.csc_matrix((self._Ax.copy(), s_indices, s_indptr), shape=(m + n, n))
        self._l = np.concatenate([st.l, st.lb])
        self._u = np.concatenate([st.u, st.ub])
        self._zeros_x = np.zeros(n)
        self._zeros_y = np.zeros(m + n)
        settings = dict(self.settings)
        self._refine = bool(settings.pop("refine_interior"))
        self._retry = bool(settings.pop("retry_tighter"))
        self._lu: Any = None
        algebra = settings.pop("algebra", None)
        self._osqp = osqp.OSQP() if algebra is None else osqp.OSQP(algebra=algebra)
        self._osqp.setup(P_triu, st.q, A_stack, self._l, self._u, **settings)

    def _update_backend(self, changed: frozenset[str]) -> None:
        """Map the changed fields onto OSQP's vectors and matrix values."""
        st, m = self.state, self.state.m
        kwargs: dict[str, np.ndarray] = {}
        if "q" in changed:
            kwargs["q"] = st.q
        if "l" in changed or "lb" in changed:
            self._l[:m] = st.l
            self._l[m:] = st.lb
            kwargs["l"] = self._l
        if "u" in changed or "ub" in changed:
            self._u[:m] = st.u
            self._u[m:] = st.ub
            kwargs["u"] = self._u
        if "P_data" in changed:
            kwargs["Px"] = st.P.data[self._p_src]
            self._lu = None
        if "A_data" in changed:
            self._Ax[self._a_pos] = st.A.data
            kwargs["Ax"] = self._Ax
        self._osqp.update(**kwargs)

    def _solve_backend(self, warm: WarmPoint | None) -> RawResult:
        """Warm (or cold) start, run OSQP, map its status."""
        if warm is None:
            self._osqp.warm_start(x=self._zeros_x, y=self._zeros_y)
        else:
            self._osqp.warm_start(x=warm[0], y=np.concatenate((warm[1], warm[2])))
        t0 = time.perf_counter()
        x, y, info = self._run()
        elapsed = time.perf_counter() - t0
        status = _STATUS_BY_VALUE.get(int(info.status_val), SolveStatus.FAILED)
        iterations = int(info.iter)
        # A failed polish leaves x only eps-accurate (feasibility and optimality); "solved
        # inaccurate" means OSQP ran out of iterations near the answer. Both continue once
        # from the last iterate with tighter tolerances.
        if self._retry and (
            status is SolveStatus.INACCURATE
            or (status is SolveStatus.SOLVED and info.status_polish < 0)
        ):
            x, y, info, extra = self._retry_tighter()
            elapsed += extra
            status = _STATUS_BY_VALUE.get(int(info.status_val), SolveStatus.FAILED)
            iterations += int(info.iter)
        m = self.state.m
        if (self._refine and status is SolveStatus.SOLVED
                and info.status_polish == _POLISH_NO_ACTIVE_SET):
            x = self._refined(x)
        return RawResult(
            status=status,
            x=x,
            y=y[:m],
            z_box=y[m:],
            iterations=iterations,
            solve_time_s=elapsed,
            message=f"osqp: {info.status} (polish status {info.status_polish})",
        )

    def _refined(self, x: np.ndarray) -> np.ndarray:
        """Iterative refinement of an interior optimum on ``P x = -q``.

        Returns the refined point if it is at least as feasible as ``x`` (it should be:
        no constraint was active), else ``x`` unchanged.
        """
        st = self.state
        if self._lu is None:
            from scipy.sparse.linalg import splu

            delta = 1e-9 * max(1.0, float(np.max(np.abs(st.P.diagonal()), initial=0.0)))
            self._lu = splu(sp.csc_matrix(st.P + delta * sp.eye(st.n, format="csc")))
        xr = x.copy()
        for _ in range(3):
            xr -= self._lu.solve(st.P @ xr + st.q)
        before = primal_residual(st.A, x, st.l, st.u, st.lb, st.ub)
        after = primal_residual(st.A, xr, st.l, st.u, st.lb, st.ub)
        return xr if after <= max(before, 0.0) else x

    def _feasible(self, x: np.ndarray) -> bool:
        """Whether ``x`` passes the shared primal check (the base class repeats it)."""
        st = self.state
        return primal_residual(st.A, x, st.l, st.u, st.lb, st.ub) <= self.primal_tol

    def _run(self) -> tuple[np.ndarray, np.ndarray, Any]:
        """One OSQP solve; returns fresh (x, y) arrays and the info object.

        Calls the compiled solver object directly when the wrapper exposes it: the
        wrapper's ``solve`` copies every info field into a namespace on each call,
        which measured ~30 us, a large share of a 20-variable solve.
        """
        ext = getattr(self._osqp, "_solver", None)
        if ext is None or not hasattr(ext, "solution"):
            res = self._osqp.solve(raise_error=False)
            return res.x, res.y, res.info
        ext.solve()
        sol = ext.solution
        return sol.x, sol.y, ext.info

    def _retry_tighter(self) -> tuple[np.ndarray, np.ndarray, Any, float]:
        """Continue the current solve with tighter eps; returns (x, y, info, seconds)."""
        eps_abs = float(self.settings["eps_abs"])
        eps_rel = float(self.settings["eps_rel"])
        max_iter = int(self._osqp.settings.max_iter)
        self._osqp.update_settings(eps_abs=eps_abs * _RETRY_FACTOR,
                                   eps_rel=eps_rel * _RETRY_FACTOR,
                                   max_iter=max_iter * _RETRY_ITER_FACTOR)
        try:
            t0 = time.perf_counter()
            x, y, info = self._run()  # resumes from the last iterate
            return x, y, info, time.perf_counter() - t0
        finally:
            self._osqp.update_settings(eps_abs=eps_abs, eps_rel=eps_rel, max_iter=max_iter)

"""The risk-adaptive longitudinal shield: ``Shield.filter``."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rarl_safe.shield import barrier
from rarl_safe.shield._fast import any_true, clip, indices, with_zero
from rarl_safe.shield._inputs import lane_vector as _lane_vector
from rarl_safe.shield._inputs import vector as _vector
from rarl_safe.shield._qp_rows import connected_to as _component
from rarl_safe.shield.comfort import ComfortBounds, comfort_bounds
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.conflict import yield_obstacles
from rarl_safe.shield.joint_qp import JointQP
from rarl_safe.shield.lane_change import admit_lane_changes
from rarl_safe.shield.result import ShieldResult
from rarl_safe.shield.scene import Scene
from solvers import QPSolver, Solution

if TYPE_CHECKING:  # the predictive shield imports this module, and casadi lazily
    from rarl_safe.shield.mpc import MPCConfig, PredictiveShield

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


class Shield:
    """Filters proposed accelerations of many vehicles through one joint CBF-QP.

    The QP (docs/shield.md) is solved in closed form where its structure allows:
    without speed-up its optimum is the greatest feasible point, reached by a
    monotone sweep; otherwise the vehicles coupled by rows go to one QP on a
    persistent solver workspace. Every answer is checked against the exact rows;
    anything infeasible, failed or wrong is replaced by maximum braking, which is
    proven to satisfy every row on the safe set.
    """

    def __init__(
        self,
        config: ShieldConfig | None = None,
        backend: str = "osqp",
        solver_settings: dict[str, Any] | None = None,
        mode: str = "one_step",
        mpc: MPCConfig | None = None,
        *,
        verified: bool = False,
        rescue_backend: str | None = "clarabel",
    ) -> None:
        """``mode="mpc"`` filters through the predictive shield (casadi, docs/shield_mpc.md)
        configured by ``mpc``; the default is the one-step CBF-QP. ``verified=True`` refuses a
        configuration whose proof (``rarl-safe verify``, cached) does not pass.
        ``rescue_backend``: a second QP backend tried once when ``backend`` returns no
        solution (OSQP can hit its iteration limit on ill-conditioned speed-up QPs), before
        the fallback; built on first use, ``None`` to go straight to the fallback. Each use
        is counted in ``qp_rescues``."""
        if mode not in ("one_step", "mpc"):
            raise ValueError(f"Shield mode must be 'one_step' or 'mpc', got {mode!r}")
        self.config = config if config is not None else ShieldConfig()
        if verified:
            from rarl_safe.verify.cache import require_verified  # lazy: z3, no import cycle

            require_verified(self.config)
        self.backend = backend
        self.mode = mode
        self._predictive: PredictiveShield | None = None
        if mode == "mpc":
            from rarl_safe.shield.mpc import MPCConfig as _MPCConfig
            from rarl_safe.shield.mpc import PredictiveShield as _PredictiveShield

            self._predictive = _PredictiveShield(
                self.config, mpc or _MPCConfig(), backend, solver_settings
            )
        # The shield checks (and if need be repairs) every answer against the exact rows
        # itself, at check_tol_mps2; the solver's own acceptance test only has to reject
        # answers too far off to repair.
        settings = {"primal_tol": self.config.repair_tol_mps2, **(solver_settings or {})}
        self._qp = JointQP(backend, settings)
        self._settings = settings
        self.rescue_backend = rescue_backend if rescue_backend != backend else None
        self._rescue: JointQP | None = None
        self.qp_rescues = 0

    @property
    def solver(self) -> QPSolver:
        """The persistent QP solver of the joint QP (its ``state`` is the last QP solved)."""
        return self._qp.solver

    @property
    def qp_setups(self) -> int:
        """How many times the QP workspace was built (once per sparsity pattern)."""
        return self._qp.setups

    def required_gap_m(
        self, follower_speed_mps: ArrayLike, leader_speed_mps: ArrayLike, risk: ArrayLike
    ) -> FloatArray:
        """d_safe(v_follower, v_leader; risk) [m], vectorised."""
        return barrier.required_gap_m(follower_speed_mps, leader_speed_mps, risk, self.config)

    def filter(
        self,
        scene: Scene,
        *,
        accel_mps2: ArrayLike,
        risk: ArrayLike,
        weight: ArrayLike | None = None,
        lane_change: ArrayLike | None = None,
    ) -> ShieldResult:
        """Return the safe accelerations closest (weighted) to the proposal.

        ``accel_mps2`` and ``risk`` are (N,); entries of uncontrolled vehicles are
        ignored. ``weight`` (N,) > 0 weighs each vehicle's squared change (default 1);
        it matters only when the QP may speed vehicles up (``allow_speedup``).
        ``lane_change`` (N,) int in {-1 right, 0 keep, +1 left}: proposed lane changes,
        admitted against ``scene.lateral`` (docs/shield.md); the relations an admitted
        change creates are appended to the scene before the accelerations are solved.
        """
        if self._predictive is not None:
            return self._predictive.filter(
                scene, accel_mps2=accel_mps2, risk=risk, weight=weight, lane_change=lane_change
            )
        start = time.perf_counter()
        cfg = self.config
        n = scene.n_vehicles
        ctrl = scene.controlled
        proposal = _vector(accel_mps2, n, "accel_mps2", ctrl, scene)
        risk_v = _vector(risk, n, "risk", ctrl, scene)
        if any_true((risk_v < 0.0) | (risk_v > 1.0)):
            bad = ctrl & ((risk_v < 0.0) | (risk_v > 1.0))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(
                    f"risk[{i}] = {float(risk_v[i])} (vehicle {scene.name(i)}) is outside [0, 1]"
                )
        w = None if weight is None else _vector(weight, n, "weight", ctrl, scene)
        if w is not None and (ctrl & (w <= 0.0)).any():
            i = int(np.flatnonzero(ctrl & (w <= 0.0))[0])
            raise ValueError(f"weight[{i}] = {float(w[i])} (vehicle {scene.name(i)}) must be > 0")

        a_lo, a_hi = barrier.actuation_interval(scene.speed_mps, cfg)
        proposal = np.where(ctrl, proposal, 0.0)
        clipped = clip(proposal, a_lo, a_hi)
        clipped[~ctrl] = 0.0
        lanes = None
        if lane_change is not None:
            lanes = admit_lane_changes(
                scene, _lane_vector(lane_change, n, ctrl, scene), clipped, risk_v, cfg
            )
            if lanes.extra_pairs.size:
                # relations derived from the (validated) scene itself: no second check
                scene = scene._with_trusted_relations(
                    lanes.extra_pairs, lanes.extra_gaps_m, lanes.extra_comfort
                )
        conflict_stop = None
        if scene.conflicts.size:
            conflict_stop, stop_rows, stop_gaps = yield_obstacles(
                scene.conflicts, scene.speed_mps, ctrl, risk_v, cfg
            )
            if stop_rows.size:
                scene = scene._with_trusted_relations(stop_rows, stop_gaps)
        rowset = barrier.build_rows(scene, risk_v, a_lo, a_hi, barrier.joint_relations(scene), cfg)
        rows = rowset.rows

        accel, status = clipped, "unchanged"
        fallback = np.zeros(n, dtype=bool)
        solution: Solution | None = None
        comfort = (
            comfort_bounds(scene, risk_v, a_lo, a_hi, cfg) if any_true(scene.comfort) else None
        )
        with_comfort = None
        if comfort is not None:
            with_comfort = self._filter_comfort(clipped, a_lo, a_hi, ctrl, rows, w, comfort)
        if with_comfort is not None:
            accel, solution, fallback, status = with_comfort
        # A proposal is returned unchanged only if it satisfies every row up to the rounding
        # of evaluating it: one missing a row by more, however little, is lowered to the
        # bound (the lemmas cover commands that satisfy the rows).
        elif rows.size and _misses_rows(rows, clipped):
            upper = a_hi if cfg.allow_speedup else np.maximum(clipped, a_lo)
            settled = None
            if cfg.closed_form and not cfg.allow_speedup:
                settled = _greatest_feasible(clipped, a_lo, rows, cfg.sweep_limit)
            if settled is not None:
                accel, status = settled, "closed_form"
            else:
                accel, solution, fallback, status = self._solve(clipped, upper, a_lo, ctrl, rows, w)
            viol = rows.violation(accel)
            if viol.max() > 0.0:
                accel = _repair(accel, viol, rows, a_lo, cfg)
                broken = rows.violation(accel) > cfg.check_tol_mps2
                if any_true(broken):
                    fallback |= _component(broken, rows, n)
                    accel = np.where(fallback, a_lo, accel)
                    status = "fallback"
            if settled is None:
                accel = np.where(ctrl, clip(accel, a_lo, a_hi), 0.0)
        return ShieldResult(
            scene=scene,
            accel_mps2=accel,
            proposal_mps2=proposal,
            risk=risk_v,
            clipped_mps2=clipped,
            intervened=ctrl & (np.abs(accel - proposal) > 1e-9),
            fallback=fallback,
            status=status,
            solve_time_s=time.perf_counter() - start,
            qp_solution=solution,
            rowset=rowset,
            lanes=lanes,
            conflict_stop=conflict_stop,
            comfort=comfort,
        )

    def _filter_comfort(
        self,
        clipped: FloatArray,
        a_lo: FloatArray,
        a_hi: FloatArray,
        ctrl: BoolArray,
        rows: barrier.Rows,
        weight: FloatArray | None,
        comfort: ComfortBounds,
    ) -> tuple[FloatArray, Solution | None, BoolArray, str] | None:
        """The filter with comfort lower bounds (docs/constraints/comfort.md), checked and
        repaired like the plain path; None if the sweep does not settle (a ring of controlled
        vehicles): then the plain path decides and the bounds are reported as overridden.

        ``star``, the greatest point of the ego's own rows with the egos' upper bounds raised
        to their comfort bounds, is exact and feasible; where it lies below a bound, own
        safety wins and the bound is lowered to it, so the QP with the bounds is feasible
        (``star`` is in it) and ``star`` is its answer if the solver fails. When no ego
        raised by its bound leads a jointly decided row, ``star`` is the QP's optimum.
        """
        cfg = self.config
        n = clipped.shape[0]
        bound = comfort.per_vehicle(n)
        has = ctrl & (bound > -np.inf)
        upper = np.where(ctrl, a_hi, 0.0) if cfg.allow_speedup else np.maximum(clipped, bound)
        star = (
            _greatest_feasible(upper, a_lo, rows, cfg.sweep_limit) if rows.size else upper.copy()
        )
        if star is None:
            return None
        lower = np.where(has, np.maximum(a_lo, np.minimum(bound, star)), a_lo)
        raised = has & (bound > clipped)
        fallback = np.zeros(n, dtype=bool)
        solution: Solution | None = None
        leads = rows.leader[rows.leader >= 0]
        if cfg.closed_form and not cfg.allow_speedup and not any_true(raised[leads]):
            accel = star
            status = "unchanged" if np.array_equal(star, clipped) else "closed_form"
        else:
            accel, solution, fallback, status = self._solve(
                clipped, upper, lower, ctrl, rows, weight, floor=star
            )
            if status == "fallback":  # solver failure: the exact feasible point instead
                accel, fallback, status = star.copy(), np.zeros(n, dtype=bool), "closed_form"
            accel = np.where(ctrl, clip(accel, lower, upper), 0.0)
        viol = rows.violation(accel) if rows.size else np.zeros(0)
        if viol.size and viol.max() > 0.0:  # own safety first: lower followers
            accel = _repair(accel, viol, rows, a_lo, cfg)
            broken = rows.violation(accel) > cfg.check_tol_mps2
            if any_true(broken):
                fallback |= _component(broken, rows, n)
                accel = np.where(fallback, a_lo, accel)
                status = "fallback"
        return accel, solution, fallback, status

    def _solve(
        self,
        clipped: FloatArray,
        upper: FloatArray,
        a_lo: FloatArray,
        ctrl: BoolArray,
        rows: barrier.Rows,
        weight: FloatArray | None,
        floor: FloatArray | None = None,
    ) -> tuple[FloatArray, Solution | None, BoolArray, str]:
        """Closed form for uncoupled vehicles, the joint QP for coupled ones.

        ``a_lo`` is the lower end of each box (maximum braking, or a comfort bound);
        ``floor`` a point known to satisfy every row inside the boxes (default ``a_lo``,
        the fallback), past which tightening never goes."""
        n = clipped.shape[0]
        coupled = rows.leader >= 0
        if self.config.closed_form:
            in_qp = np.zeros(n, dtype=bool)
            in_qp[rows.follower[coupled]] = True
            in_qp[rows.leader[coupled]] = True
        else:
            in_qp = ctrl.copy()
        limit = upper.copy()
        single = ~in_qp[rows.follower]
        np.minimum.at(limit, rows.follower[single], rows.bound[single])
        accel = np.where(in_qp, clipped, np.maximum(np.minimum(clipped, limit), a_lo))
        # Presolve: a vehicle whose interval is a point (standing still, proposing to brake)
        # is no decision variable; a degenerate box trips interior-point solvers.
        fixed = in_qp & (upper <= a_lo)
        if any_true(fixed):
            accel[fixed] = a_lo[fixed]
            in_qp &= ~fixed
        qp_rows = in_qp[rows.follower]
        fallback = np.zeros(n, dtype=bool)
        idx = indices(in_qp)
        if idx.size == 0:
            return accel, None, fallback, "closed_form"
        local = np.full(n + 1, -1, dtype=np.int64)
        local[idx] = np.arange(idx.size)
        leader = rows.leader[qp_rows]
        kappa = rows.kappa[qp_rows]
        # A fixed leader's term is a constant of the row.
        lead_fixed = fixed[leader] & (leader >= 0)
        bound = rows.bound[qp_rows] + np.where(lead_fixed, kappa * with_zero(a_lo)[leader], 0.0)
        leader = np.where(lead_fixed, -1, leader)
        kappa = np.where(lead_fixed, 0.0, kappa)
        # Tighten against solver tolerance, but never past the joint fallback.
        point = a_lo if floor is None else floor
        at_fallback = point[rows.follower[qp_rows]] - kappa * with_zero(point)[leader]
        bound_qp = np.maximum(bound - self.config.qp_margin_mps2, at_fallback)
        w = np.ones(idx.size) if weight is None else weight[idx]
        col, lead_col = local[rows.follower[qp_rows]], local[leader]
        keep = self._qp.parallel_free(col, lead_col, kappa, bound_qp)
        if keep is not None:  # parallel rows: only the tightest of each goes to the solver
            col, lead_col, kappa, bound_qp = col[keep], lead_col[keep], kappa[keep], bound_qp[keep]
        args = (clipped[idx], w, a_lo[idx], upper[idx], col, lead_col, kappa, bound_qp)
        solution = self._qp.solve(*args)
        if (solution.x is None or not np.all(np.isfinite(solution.x))) and self.rescue_backend:
            if self._rescue is None:
                self._rescue = JointQP(self.rescue_backend, dict(self._settings))
            solution = self._rescue.solve(*args)
            self.qp_rescues += 1
        if solution.x is None or not np.all(np.isfinite(solution.x)):
            fallback[idx] = True
            accel[idx] = a_lo[idx]
            return accel, solution, fallback, "fallback"
        accel[idx] = clip(solution.x, a_lo[idx], upper[idx])
        return accel, solution, fallback, "qp"


#: A row evaluated in floats is off by at most a few units in the last place of its terms.
_ROUNDING = 8.0 * float(np.finfo(np.float64).eps)


def _misses_rows(rows: barrier.Rows, accel: FloatArray) -> bool:
    """Does ``accel`` miss a row by more than the rounding of evaluating that row?"""
    viol = rows.violation(accel)
    if viol.max() <= 0.0:  # the common case, at the cost of the plain check
        return False
    ext = with_zero(accel)
    scale = np.abs(ext[rows.follower]) + np.abs(rows.kappa * ext[rows.leader]) + np.abs(rows.bound)
    return any_true(viol > _ROUNDING * scale)


def _greatest_feasible(
    clipped: FloatArray, a_lo: FloatArray, rows: barrier.Rows, sweep_limit: int
) -> FloatArray | None:
    """The greatest point of {a_lo <= a <= clipped, rows}, or None if sweeps do not settle.

    Every row reads ``a_f <= bound + kappa a_l`` with ``kappa >= 0``, so the feasible set is
    closed under componentwise max and its greatest element is the QP's optimum for any
    weights. Sweeping down from the proposal reaches it exactly after (longest chain of
    controlled vehicles + 1) sweeps; a cycle of controlled vehicles may need more, and then
    the QP decides.
    """
    accel = clipped
    for _ in range(sweep_limit):
        limit = clipped.copy()
        np.minimum.at(limit, rows.follower, rows.bound + rows.kappa * with_zero(accel)[rows.leader])
        new = np.maximum(limit, a_lo)
        if not np.count_nonzero(new != accel):  # settled (exactly, on a chain)
            return new
        accel = new
    return None


def _repair(
    accel: FloatArray,
    viol: FloatArray,
    rows: barrier.Rows,
    a_lo: FloatArray,
    cfg: ShieldConfig,
    sweeps: int = 50,
) -> FloatArray:
    """Lower followers whose rows an answer misses by at most ``repair_tol_mps2``.

    Solvers stop at a tolerance (and OSQP's polishing fails on degenerate corners,
    e.g. every vehicle at maximum braking). Lowering a follower only tightens rows
    in which it leads, so a few vectorised sweeps settle; the result is checked
    again afterwards, and anything left broken falls back. Every positive miss is
    repaired, however small: what the final check then lets through at
    ``check_tol_mps2`` is rounding, not a solver's miss (docs/verify.md, assumptions).
    """
    # A row missed by more than repair_tol_mps2 is no tolerance effect: its component falls
    # back (the caller's check); every other miss is repaired.
    fixable = viol <= cfg.repair_tol_mps2
    for _ in range(sweeps):
        bad = (viol > 0.0) & fixable
        if not any_true(bad):
            break
        lead = with_zero(accel)[rows.leader]
        limit = accel.copy()
        np.minimum.at(limit, rows.follower[bad], (rows.bound + rows.kappa * lead)[bad])
        lowered = np.maximum(limit, a_lo)
        if np.array_equal(lowered, accel):
            break  # settled: what is left is rounding (or a row no command in the box meets)
        accel = lowered
        viol = rows.violation(accel)
    return accel

"""Predictive safety filter: the barrier over a horizon, one casadi NLP per pattern.

``PredictiveShield.filter`` has the signature and the result type of ``Shield.filter``.
Decision variables are every controlled vehicle's acceleration over ``H`` steps (speeds
are exact ballistic states, ``v >= 0`` at every step); uncontrolled leaders brake at
``B_L`` over the whole horizon, controlled leaders follow their own plan, obstacles stand
still. With ``MPCConfig.invariant_horizon`` (the default) every relation that starts safe
must keep ``h_k >= 0`` at every step of the horizon, and the first action must satisfy the
linear one-step rows built with decay rate 1 (``h(x_1) >= 0``, ``barrier.build_rows``);
with it off, the horizon keeps the per-step decay and the first action the one-step
shield's own rows. The first-action rows are the safety guarantee, checked after every
solve; anything else falls back to the one-step answer. docs/shield_mpc.md has the
formulation, the safety argument and the measurements.
casadi is imported only when a ``PredictiveShield`` is constructed.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rarl_safe._config import check_field_types
from rarl_safe.shield.barrier import (
    Rows,
    actuation_interval,
    build_rows,
    joint_relations,
    step_exact,
)
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.result import ShieldResult
from rarl_safe.shield.scene import Scene
from rarl_safe.shield.shield import Shield

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MPCConfig:
    """Horizon and objective of the predictive shield."""

    horizon_steps: int = 10
    """H: the first step lasts ``dt_s``, the H - 1 later ones ``plan_dt_s`` each."""
    plan_dt_s: float = 0.3
    """Length of the later (planning) steps [s]; at most twice the smallest response time."""
    later_weight: float = 0.01
    """Weight of the later actions' squared deviation from the proposal (first action: 1)."""
    row_margin_mps2: float = 1e-6
    """The first-step rows are tightened by this much (never past the fallback) in the NLP."""
    max_iter: int = 200
    """IPOPT iteration limit; hitting it means: one-step answer."""
    invariant_horizon: bool = True
    """True: ``h_k >= 0`` at every step k = 1..H (no decay rate) and the first action gated
    on the one-step rows with decay rate 1 (``h(x_1) >= 0``); False: the per-step decay
    ``h_k >= (1 - gamma)^(dt_k/dt) h_{k-1}`` and the one-step shield's own rows (never less
    conservative than the one-step shield). Recovering relations: ``h_k >= h_{k-1}`` either way."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        if not (isinstance(self.horizon_steps, int) and self.horizon_steps >= 1):
            raise ValueError(
                f"MPCConfig.horizon_steps must be an int >= 1, got {self.horizon_steps}"
            )
        for name in ("plan_dt_s", "later_weight", "row_margin_mps2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"MPCConfig.{name} must be finite and >= 0, got {value!r}")
        if self.plan_dt_s <= 0.0:
            raise ValueError(f"MPCConfig.plan_dt_s must be positive, got {self.plan_dt_s}")


def _take(ca: Any, vec: Any, idx: list[int]) -> Any:
    """``vec[idx]`` as a column for any length (casadi makes a 1x1 source a row)."""
    return ca.vertcat(*[vec[i] for i in idx]) if idx else ca.SX(0, 1)


class _Problem:
    """One NLP for a fixed (controlled vehicles, relations, rows) pattern, plus its warm start."""

    def __init__(
        self,
        cfg: ShieldConfig,
        mcfg: MPCConfig,
        n_c: int,
        rel: tuple[NDArray[np.int64], NDArray[np.int64]],
        row: tuple[NDArray[np.int64], NDArray[np.int64]],
    ) -> None:
        import casadi as ca

        h, k = mcfg.horizon_steps, rel[0].size
        self.n_c, self.k, self.h = n_c, k, h
        self.dts = np.array([cfg.dt_s] + [mcfg.plan_dt_s] * (h - 1))
        acc, vel, pos = (ca.SX.sym(s, n_c, h) for s in ("a", "v", "s"))  # states at 1..H
        epi = ca.SX.sym("m", k, h)  # epigraph of max(0, D) at steps 1..H
        v0, prop, w = (ca.SX.sym(s, n_c) for s in ("v0", "p", "w"))
        g0, d0, tau, h0 = (ca.SX.sym(s, k) for s in ("g0", "d0", "tau", "h0"))
        rho, lead_v, lead_s = (ca.SX.sym(s, k, h) for s in ("rho", "u", "s"))
        kappa = ca.SX.sym("kappa", row[0].size)
        f_idx, l_idx = rel[0].tolist(), rel[1].tolist()
        dec = [j for j in range(k) if l_idx[j] >= 0]
        par = [j for j in range(k) if l_idx[j] < 0]
        lead_dec = [l_idx[j] for j in dec]
        bf2, bl2 = 2.0 * cfg.brake_mps2, 2.0 * cfg.leader_brake
        speed, dist = v0, ca.SX.zeros(n_c)
        h_prev: Any = h0
        g_blocks: list[Any] = []
        aux: list[Any] = []
        for step in range(h):
            dt = float(self.dts[step])
            a_k, v_k, s_k = acc[:, step], vel[:, step], pos[:, step]
            g_blocks += [v_k - speed - dt * a_k, s_k - dist - dt * speed - 0.5 * dt * dt * a_k]
            speed, dist = v_k, s_k
            u, s = ca.SX.zeros(k), ca.SX.zeros(k)
            if par:
                u[par] = lead_v[par, step]
                s[par] = lead_s[par, step]
            if dec:
                u[dec] = _take(ca, speed, lead_dec)
                s[dec] = _take(ca, dist, lead_dec)
            vf = _take(ca, speed, f_idx)
            b = g0 + s - _take(ca, dist, f_idx) - d0 - tau * vf
            d = vf * vf / bf2 - u * u / bl2
            g_blocks += [epi[:, step] - d, b - epi[:, step] - rho[:, step] * h_prev]
            aux.append(d)
            h_prev = b - epi[:, step]
        a0 = ca.vertcat(acc[:, 0], 0.0)  # index n_c reads 0: no leader in the row
        lead0 = _take(ca, a0, [int(x) if x >= 0 else n_c for x in row[1]])
        g_blocks.append(_take(ca, a0, row[0].tolist()) - kappa * lead0)
        cost = ca.sumsqr(ca.sqrt(w) * (acc[:, 0] - prop))
        for step in range(1, h):
            cost += mcfg.later_weight * self.dts[step] / cfg.dt_s * ca.sumsqr(acc[:, step] - prop)
        x = ca.vertcat(ca.vec(acc), ca.vec(vel), ca.vec(pos), ca.vec(epi))
        p = ca.vertcat(v0, prop, w, g0, d0, tau, h0, ca.vec(rho), ca.vec(lead_v), ca.vec(lead_s))
        p = ca.vertcat(p, kappa)
        opts: dict[str, Any] = {
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": mcfg.max_iter,
            "ipopt.tol": 1e-6,
            "ipopt.warm_start_init_point": "yes",
            "ipopt.mu_init": 1e-4,
        }
        nlp = {"x": x, "p": p, "f": cost, "g": ca.vertcat(*g_blocks)}
        self.solver = ca.nlpsol("mpc", "ipopt", nlp, opts)
        self.aux = ca.Function("aux", [x, p], [ca.horzcat(*aux)])
        self.block = 2 * (k + n_c)
        self.last: dict[str, FloatArray] | None = None

    def warm_plan(self, a0: FloatArray, brake_plan: FloatArray) -> FloatArray:
        """Initial plan: ``a0`` first, then the shifted previous plan (or maximum braking)."""
        plan = brake_plan.copy()
        if self.last is not None:
            prev = self.last["x"][: self.n_c * self.h].reshape(self.h, self.n_c).T
            if self.h > 2 and self.dts[1] == self.dts[0]:  # one rate: shift by one step
                plan[:, 1:-1] = prev[:, 2:]
                plan[:, -1] = prev[:, -1]
            else:  # later steps longer than dt: the previous plan's later steps stay in place
                plan[:, 1:] = prev[:, 1:]
        plan[:, 0] = a0
        return plan


class PredictiveShield:
    """Model-predictive safety filter with the one-step shield's guarantee on the first action."""

    def __init__(
        self,
        config: ShieldConfig | None = None,
        mpc: MPCConfig | None = None,
        backend: str = "osqp",
        solver_settings: dict[str, Any] | None = None,
    ) -> None:
        import casadi  # noqa: F401  (fail here, not mid-run, when casadi is missing)

        self.config = config if config is not None else ShieldConfig()
        self.mpc = mpc if mpc is not None else MPCConfig()
        if self.mpc.plan_dt_s > 2.0 * self.config.risk.response_time_s[0]:
            raise ValueError(
                f"MPCConfig.plan_dt_s={self.mpc.plan_dt_s} exceeds twice the smallest response "
                "time; the braking invariance that keeps the horizon feasible needs tau >= dt/2"
            )
        self.one_step = Shield(self.config, backend, solver_settings)
        # The first-action rows: the one-step shield's, or with decay rate 1 (h(x_1) >= 0).
        risk_1 = dataclasses.replace(self.config.risk, decay_rate=(1.0, 1.0))
        self.gate_config = (
            dataclasses.replace(self.config, risk=risk_1)
            if self.mpc.invariant_horizon
            else self.config
        )
        self.gate_shield = (
            Shield(self.gate_config, backend, solver_settings)
            if self.mpc.invariant_horizon
            else self.one_step
        )
        self._problems: dict[tuple[Any, ...], _Problem] = {}
        self.nlp_setups = 0
        self.nlp_failures = 0
        self.row_rejections = 0
        self.last_iterations = 0

    def filter(
        self,
        scene: Scene,
        *,
        accel_mps2: ArrayLike,
        risk: ArrayLike,
        weight: ArrayLike | None = None,
        lane_change: ArrayLike | None = None,
    ) -> ShieldResult:
        """Like ``Shield.filter``; ``status`` is "mpc" when the NLP's first action was used,
        "mpc_fallback" when the one-step answer replaced it, else the one-step status."""
        start = time.perf_counter()
        base = self.one_step.filter(
            scene, accel_mps2=accel_mps2, risk=risk, weight=weight, lane_change=lane_change
        )
        rows = base.rows
        if base.status == "unchanged" or rows is None or rows.size == 0:
            return base  # the proposal keeps every row: nothing to plan around
        cfg = self.config
        full = base.scene  # with the relations of admitted lane changes and conflict stops
        ctrl_idx = np.flatnonzero(full.controlled)
        n_c = ctrl_idx.size
        local = np.full(full.n_vehicles + 1, -1, dtype=np.int64)
        local[ctrl_idx] = np.arange(n_c)
        active = base.rowset.active_pair if base.rowset is not None else np.zeros(0, np.int64)
        rel_f = local[full.pairs[active, 0]]
        rel_l = local[full.pairs[active, 1]]
        row_f, row_l = local[rows.follower], local[rows.leader]
        a_lo_full, a_hi_full = actuation_interval(full.speed_mps, cfg)
        if self.mpc.invariant_horizon:  # gate: the same linear rows with decay rate 1
            joint = joint_relations(full)
            rows = build_rows(full, base.risk, a_lo_full, a_hi_full, joint, self.gate_config).rows
        key = (n_c, rel_f.tobytes(), rel_l.tobytes(), row_f.tobytes(), row_l.tobytes())
        prob = self._problems.get(key)
        if prob is None:
            prob = _Problem(cfg, self.mpc, n_c, (rel_f, rel_l), (row_f, row_l))
            self._problems[key] = prob
            self.nlp_setups += 1
        if not cfg.allow_speedup:  # like the one-step shield: only ever slow down
            a_hi_full = np.maximum(base.clipped_mps2, a_lo_full)
        first = self._solve(prob, full, base, active, rows, ctrl_idx, a_lo_full, a_hi_full, weight)
        accel, status = base.accel_mps2, "mpc_fallback"
        fallback = base.fallback
        if first is not None:
            cand = np.zeros(full.n_vehicles)
            cand[ctrl_idx] = np.minimum(np.maximum(first, a_lo_full[ctrl_idx]), a_hi_full[ctrl_idx])
            worst = float(rows.violation(cand).max())
            if worst <= 0.0:  # a smaller miss than check_tol is lowered too (shield.py)
                accel, status, fallback = cand, "mpc", np.zeros_like(fallback)
            elif worst <= cfg.repair_tol_mps2:  # solver tolerance: the one-step sweep lowers it
                plain = Scene(full.speed_mps, full.controlled, full.pairs, full.gap_m)
                proj = self.gate_shield.filter(plain, accel_mps2=cand, risk=base.risk)
                accel, status, fallback = proj.accel_mps2, "mpc", proj.fallback
            else:
                self.row_rejections += 1
        if status == "mpc" and base.comfort is not None:
            # The NLP knows no comfort bounds (docs/constraints/comfort.md): a first action
            # below one, where the one-step answer kept it, gives way to the one-step answer.
            with np.errstate(invalid="ignore"):
                floor = np.fmin(base.comfort_bound_mps2, base.accel_mps2)
                if np.any(full.controlled & (accel < floor - 1e-9)):
                    accel, status, fallback = base.accel_mps2, "mpc_fallback", base.fallback
        return dataclasses.replace(
            base,
            accel_mps2=accel,
            intervened=full.controlled & (np.abs(accel - base.proposal_mps2) > 1e-9),
            fallback=fallback,
            status=status,
            solve_time_s=time.perf_counter() - start,
        )

    def _solve(
        self,
        prob: _Problem,
        full: Scene,
        base: ShieldResult,
        active: NDArray[np.int64],
        rows: Rows,
        ctrl_idx: NDArray[np.int64],
        a_lo: FloatArray,
        a_hi: FloatArray,
        weight: ArrayLike | None,
    ) -> FloatArray | None:
        """Solve the NLP from the scene; the first action per controlled vehicle, or None."""
        cfg, sched = self.config, self.config.risk
        h, n_c, dts = prob.h, prob.n_c, prob.dts
        f, lead = full.pairs[active, 0], full.pairs[active, 1]
        r = base.risk[f]
        h0 = base.barrier_m[active]
        if self.mpc.invariant_horizon:  # h_k >= 0 (rho = 0): safe set kept, no decay rate
            decay = np.zeros((prob.k, h))
        else:
            decay = (1.0 - sched.decay(r))[:, None] ** (dts / cfg.dt_s)[None, :]
        rho = np.where((h0 >= 0.0)[:, None], decay, 1.0)  # recovery: barrier non-decreasing
        u = np.where(lead >= 0, full.speed_mps[np.maximum(lead, 0)], 0.0)
        lead_v, lead_s = np.zeros((prob.k, h)), np.zeros((prob.k, h))
        travel = np.zeros(prob.k)
        for step in range(h):  # uncontrolled leader (or obstacle): brakes at B_L, stops at 0
            u, dist = step_exact(u, -cfg.leader_brake, float(dts[step]))
            travel = travel + dist
            lead_v[:, step], lead_s[:, step] = u, travel
        v0 = full.speed_mps[ctrl_idx]
        w = np.ones(n_c) if weight is None else np.asarray(weight, dtype=float)[ctrl_idx]
        kappa = rows.kappa
        params = np.concatenate(
            [v0, base.clipped_mps2[ctrl_idx], w, full.gap_m[active], sched.standstill_gap(r)]
            + [sched.response_time(r), h0]
            + [m.ravel(order="F") for m in (rho, lead_v, lead_s)]
            + [kappa]
        )
        brake = np.zeros((n_c, h))
        speed = v0.copy()
        for step in range(h):
            brake[:, step] = np.maximum(cfg.accel_min_mps2, -speed / dts[step])
            speed = speed + brake[:, step] * dts[step]
        plan = prob.warm_plan(base.accel_mps2[ctrl_idx], brake)
        vel, pos = np.zeros((n_c, h)), np.zeros((n_c, h))
        speed, dist = v0.copy(), np.zeros(n_c)
        for step in range(h):
            dt = dts[step]
            dist = dist + speed * dt + 0.5 * dt * dt * plan[:, step]
            speed = np.maximum(speed + dt * plan[:, step], 0.0)
            vel[:, step], pos[:, step] = speed, dist
        x0 = np.concatenate([m.ravel(order="F") for m in (plan, vel, pos)] + [np.zeros(prob.k * h)])
        epi0 = np.maximum(np.asarray(prob.aux(x0, params)), 0.0)
        x0[3 * n_c * h :] = epi0.ravel(order="F")
        vcap = np.maximum(cfg.speed_max_mps, v0)
        inf_s, inf_k = np.full(n_c * h, np.inf), np.full(prob.k * h, np.inf)
        amin, amax, zk = cfg.accel_min_mps2, cfg.accel_max_mps2, np.zeros(prob.k * h)
        rest = n_c * (h - 1)
        lo = [a_lo[ctrl_idx], np.full(rest, amin), np.zeros(n_c * h), -inf_s, zk]
        hi = [a_hi[ctrl_idx], np.full(rest, amax), np.tile(vcap, h), inf_s, inf_k]
        lbx, ubx = np.concatenate(lo), np.concatenate(hi)
        lbg_step = np.zeros(prob.block)
        ubg_step = np.concatenate([np.zeros(2 * n_c), np.full(2 * prob.k, np.inf)])
        # First-step rows, tightened against solver tolerance but never past the fallback.
        at_fallback = rows.lhs(a_lo)
        row_ub = np.maximum(rows.bound - self.mpc.row_margin_mps2, at_fallback)
        lbg = np.concatenate([np.tile(lbg_step, h), np.full(rows.size, -np.inf)])
        ubg = np.concatenate([np.tile(ubg_step, h), row_ub])
        args: dict[str, Any] = {"x0": x0, "p": params, "lbx": lbx, "ubx": ubx}
        args.update(lbg=lbg, ubg=ubg)
        if prob.last is not None:
            b = prob.block
            lam_g = prob.last["lam_g"].copy()
            if h > 2 and dts[1] == dts[0]:
                lam_g[: b * (h - 1)] = lam_g[b : b * h]
            args.update(lam_g0=lam_g, lam_x0=prob.last["lam_x"])
        try:
            sol: dict[str, Any] = prob.solver(**args)
        except RuntimeError:
            sol = {}
        stats = prob.solver.stats()
        self.last_iterations = int(stats.get("iter_count", 0))
        out = {key: np.asarray(value).ravel() for key, value in sol.items()}
        if not (stats.get("success", False) and np.all(np.isfinite(out.get("x", np.nan)))):
            self.nlp_failures += 1
            prob.last = None
            return None
        prob.last = out
        return out["x"][:n_c]

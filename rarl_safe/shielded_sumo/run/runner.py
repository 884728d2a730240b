"""The run behind ``rarl-safe shield``: a scenario, a controller, the risk posterior and the
shield in the loop, and the metrics.

Per step: the controller proposes (validated: :func:`rarl_safe.controllers.check_proposal`),
the acceleration is clipped to the actuation interval (as the environment does) and lane
changes towards a lane the road does not have are dropped (the environment ignores them);
with the shield, the posterior risk of every vehicle is updated on the scene and the proposals
go through :meth:`rarl_safe.shield.Shield.filter` (lane changes and junction conflicts
included); the commands are applied and SUMO steps. Every collision is classified by
:class:`rarl_safe.shielded_sumo.closed_loop.FaultJudge` (docs/shield_sumo.md defines "at fault").

Metrics (all over the run): ``collisions_total`` (every collision SUMO reported, human-human
background contacts included), ``collisions_controlled_involved``, ``collisions_at_fault``
(a controlled vehicle at fault), ``throughput_veh_per_h`` (vehicles past the scenario's
measurement loops per hour of simulated time), ``mean_speed_mps`` (controlled vehicles, per
vehicle-step), ``travel_time_s`` (mean depart-to-arrival time of the controlled vehicles that
arrived; null if none did), ``intervention_rate`` (controlled vehicle-steps whose acceleration
the shield changed or whose lane change it refused, over all controlled vehicle-steps),
``mean_intervention_mps2`` (mean |change| over the vehicle-steps whose acceleration changed),
``fallback_steps`` (controlled vehicle-steps on the fallback, maximum braking) and the wall
time per step of the shield and of the risk update (milliseconds; compilation and caches are
warmed before the first timed step by a throw-away filter: ``warmup_ms``). Liveness: ``deadlock_s``
(seconds the network stood still, mean speed below 0.1 m/s, in spells of 60 s or longer),
``vehicles_stuck_60s`` (most vehicles at once that had stood for 60 s) and ``deadlocks`` (the
wait-for graph and its cycles of each: :mod:`scenarios.sumo.deadlock`); ``windows``: the same
kind of figures per 5 simulated minutes (:mod:`rarl_safe.shielded_sumo.run.windows`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np

from rarl_safe.controllers import Controller, check_proposal, make_controller
from rarl_safe.shielded_sumo.closed_loop import (
    FaultJudge,
    controlled_ids,
    road_allows,
    shield_config_for,
)
from rarl_safe.shielded_sumo.recording import WorldRecorder
from rarl_safe.shielded_sumo.run.config import ShieldRunConfig
from rarl_safe.shielded_sumo.run.windows import WindowLog
from rarl_safe.shielded_sumo.safety_filter import SumoSafetyFilter
from rarl_safe.shielded_sumo.sensing import SensingModel
from scenarios.sumo.world import World

STEP_COLUMNS: tuple[str, ...] = (
    "step", "time_s", "controlled", "accel_interventions", "lane_changes_proposed",
    "lane_changes_refused", "fallbacks", "mean_speed_mps", "shield_ms", "risk_ms",
    "collisions_total", "collisions_at_fault",
)


def _latency(ms: list[float]) -> dict[str, float | None]:
    if not ms:
        return {"mean": None, "p50": None, "p99": None, "max": None}
    arr = np.asarray(ms)
    return {"mean": float(arr.mean()), "p50": float(np.percentile(arr, 50)),
            "p99": float(np.percentile(arr, 99)), "max": float(arr.max())}


def run_shield(cfg: ShieldRunConfig, controller: Controller | None = None,
               progress: Callable[[int], None] | None = None,
               record: bool = False,
               should_stop: Callable[[], bool] | None = None, *,
               stop_when: Callable[[World], bool] | None = None) -> dict[str, Any]:
    """Run ``cfg``; return the metrics (module docstring), ``step_rows`` (one list per step,
    :data:`STEP_COLUMNS`) and the at-fault collision verdicts. ``progress(k)`` is called
    after every ``k`` steps run. ``record``: also return the run's
    :class:`~rarl_safe.recording.Recording` under ``"recording"`` (the risk is then computed
    in an unshielded run too, from its own generator: the run itself is unchanged). When
    ``should_stop()`` turns true (checked before each step: Ctrl-C or SIGTERM in ``rarl-safe
    shield``) the run ends there and its metrics cover the steps run: ``steps`` counts them and
    ``partial`` is true (``steps_requested`` the asked). ``stop_when(world)``, asked after
    every step, ends the run early when true (``stopped_at_step`` then says where; e.g. a soak
    that stops a network deadlocked for minutes: with teleport off nothing would move again)."""
    seeds = np.random.SeedSequence(cfg.seed).spawn(4)  # the first three as before
    world_rng, ctrl_rng, risk_rng, sense_rng = (np.random.default_rng(s) for s in seeds)
    start = time.perf_counter()
    with World(cfg.scenario, world_rng, demand=cfg.demand, av_share=cfg.av_share,
               duration_s=cfg.steps * 0.1 + 60.0, collision_action="remove",
               junction_lookahead_m=80.0) as world:
        shield_cfg = shield_config_for(world)
        sensing = None
        if cfg.sensing.active or cfg.shield_sensing is not None:  # docs/shield_delay.md
            if cfg.shield_sensing is not None:
                shield_cfg = dataclasses.replace(shield_cfg, sensing=cfg.shield_sensing)
            sensing = SensingModel(cfg.sensing, shield_cfg.dt_s, sense_rng)
        ctrl = controller if controller is not None else make_controller(cfg.controller,
                                                                         shield_cfg)
        filt = SumoSafetyFilter(shield_cfg, world.spec.net_file, risk_rng,
                                shield=cfg.shielded, conflicts=cfg.conflicts, sensing=sensing)
        judge = FaultJudge(cut_in_window_s=shield_cfg.lane_change_duration_s)
        rec = WorldRecorder(world, {"controller": cfg.controller, "demand": cfg.demand,
                                    "seed": cfg.seed, "shielded": cfg.shielded}) if record else None
        sc = world.start()
        ctrl.reset(world, ctrl_rng)
        lo, hi = shield_cfg.accel_min_mps2, shield_cfg.accel_max_mps2
        rows: list[list[float]] = []
        shield_ms: list[float] = []
        risk_ms: list[float] = []
        depart: dict[str, float] = {}
        travel: list[float] = []
        veh_steps = changed = refused = proposed = fallbacks = either = 0
        delta_sum = speed_sum = 0.0
        seen = at_fault = 0
        risk: np.ndarray | None = None
        log = WindowLog()
        stopped: int | None = None
        warmup_ms: float | None = None
        for step in range(cfg.steps):
            if should_stop is not None and should_stop():
                break
            view = sensing.policy_view(sc) if sensing is not None else sc
            accel, lc = check_proposal(ctrl.name, sc, ctrl(view))
            accel = np.clip(accel, lo, hi)
            lc = np.where(road_allows(filt.adapter.allowed(sc), lc), lc, 0)
            ctrl_mask = sc.controlled
            n_ctrl = int(np.count_nonzero(ctrl_mask))
            s_ms = r_ms = float("nan")
            if cfg.shielded and warmup_ms is None and sc.n:
                warmup_ms = _warm_up(shield_cfg, world, sc, accel, lc, cfg)
            if cfg.shielded:
                t0 = time.perf_counter()
                risk = filt.update_risk(sc)
                t1 = time.perf_counter()
                safe_a, safe_lc, out, _ = filt.filter(sc, accel, lc)
                t2 = time.perf_counter()
                r_ms, s_ms = 1e3 * (t1 - t0), 1e3 * (t2 - t1)
                risk_ms.append(r_ms)
                shield_ms.append(s_ms)
                diff = ctrl_mask & (np.abs(safe_a - accel) > 1e-9)
                ref = ctrl_mask & (safe_lc != lc)
                n_fb = int(np.count_nonzero(out.fallback)) if out is not None else 0
            else:
                safe_a, safe_lc = accel, lc
                diff = ref = np.zeros(sc.n, dtype=bool)
                n_fb, out = 0, None
                risk = filt.update_risk(sc) if rec is not None else None
            if rec is not None:
                rec.frame(sc, risk, diff | ref, out.fallback if out is not None else None, lc, ref)
            n_diff, n_ref = int(np.count_nonzero(diff)), int(np.count_nonzero(ref))
            n_prop = int(np.count_nonzero(ctrl_mask & (lc != 0)))
            veh_steps += n_ctrl
            changed += n_diff
            refused += n_ref
            proposed += n_prop
            fallbacks += n_fb
            either += int(np.count_nonzero(diff | ref))
            delta_sum += float(np.abs(safe_a - accel)[diff].sum())
            speeds = sc.speed_mps[ctrl_mask]
            speed_sum += float(speeds.sum())
            for i in sc.controlled_idx.tolist():
                depart.setdefault(sc.ids[i], sc.time_s)
            judge.observe(sc)
            if n_ref:
                _hint_refused(world, sc, ref, lc)
            sc = world.step(safe_a, safe_lc)
            arrived = world.sumo.simulation.getArrivedIDList()
            for vid in arrived:
                if vid in depart:
                    travel.append(world.time_s - depart.pop(vid))
            events = world.collisions.events
            fault_before = at_fault
            for ev in events[seen:]:
                verdict = judge.judge(ev, controlled_ids(ev))["at_fault"]
                at_fault += verdict is not None
                if rec is not None:
                    rec.collision(ev, verdict)
            seen = len(events)
            log.step(sc.time_s, sc.speed_mps, sc.controlled, len(arrived),
                     at_fault - fault_before, s_ms, r_ms, world.deadlock.deadlock_s)
            rows.append([step, round(sc.time_s, 3), n_ctrl, n_diff, n_prop, n_ref, n_fb,
                         float(speeds.mean()) if n_ctrl else float("nan"), s_ms, r_ms,
                         seen, at_fault])
            if progress is not None:
                progress(1)
            if stop_when is not None and stop_when(world):
                stopped = step + 1
                break
        counts = world.collisions.counts()
        throughput = float(sum(world.throughput_vph().values()))
        sim_s = world.time_s
        live = world.deadlock.metrics()
    verdicts = [v for v in judge.verdicts if v["at_fault"] is not None]
    return {
        "config": asdict(cfg),
        "steps": len(rows),
        "steps_requested": cfg.steps,
        "partial": len(rows) < cfg.steps,
        "simulated_s": sim_s,
        "controlled_vehicle_steps": veh_steps,
        "collisions_total": counts["total"],
        "collisions_controlled_involved": counts["controlled_involved"],
        "collisions_at_fault": len(verdicts),
        "collisions_background": counts["background"],
        "throughput_veh_per_h": throughput,
        "mean_speed_mps": speed_sum / veh_steps if veh_steps else None,
        "travel_time_s": float(np.mean(travel)) if travel else None,
        "controlled_arrived": len(travel),
        "intervention_rate": either / veh_steps if veh_steps else 0.0,
        "accel_intervention_rate": changed / veh_steps if veh_steps else 0.0,
        "mean_intervention_mps2": delta_sum / changed if changed else 0.0,
        "lane_changes_proposed": proposed,
        "lane_changes_refused": refused,
        "fallback_steps": fallbacks,
        "shield_latency_ms": _latency(shield_ms),
        "risk_latency_ms": _latency(risk_ms),
        "shield_latency_after_first_ms": _latency(shield_ms[1:]),
        "risk_latency_after_first_ms": _latency(risk_ms[1:]),
        "stopped_at_step": stopped,
        "warmup_ms": warmup_ms,
        "wall_s": time.perf_counter() - start,
        "deadlock_s": live["deadlock_s"],
        "vehicles_stuck_60s": live["vehicles_stuck_60s"],
        "deadlocks": live["deadlocks"],
        "windows": log.close(),
        "at_fault_events": verdicts,
        "step_rows": rows,
        **({"recording": rec.recording()} if rec is not None else {}),
    }


def _warm_up(shield_cfg: Any, world: World, sc: Any, accel: np.ndarray, lc: np.ndarray,
             cfg: ShieldRunConfig) -> float:
    """Compile and fill the caches (numba kernels of the risk update, the shield's) on the
    first scene with vehicles, with a throw-away filter and generator, before the first timed
    control step: the run's own posterior and randomness are untouched. Returns its wall
    time [ms] (``warmup_ms``)."""
    t0 = time.perf_counter()
    spare = SumoSafetyFilter(shield_cfg, world.spec.net_file, np.random.default_rng(0),
                             shield=True, conflicts=cfg.conflicts)
    spare.update_risk(sc)
    spare.filter(sc, accel, lc)
    return 1e3 * (time.perf_counter() - t0)


def _hint_refused(world: World, sc: Any, refused: np.ndarray, lc: np.ndarray) -> None:
    """Tell the deadlock detector who a refused lane change waits for: the neighbours on the
    side it asked for."""
    ids = sc.ids
    for (e, nb), side in zip(sc.lat_pairs.tolist(), sc.lat_side.tolist(), strict=True):
        if refused[e] and int(np.sign(lc[e])) == int(side):
            world.deadlock.hint(ids[e], ids[nb], "refused lane change")

"""Replay a recording through the risk estimator, the context recogniser and the shield.

Every step, every vehicle gets its risk posterior; then, one vehicle at a time, the shield is
asked what it would have commanded had that human been a shielded vehicle (the others drive
as recorded, as humans the shield assumes may brake at ``leader_brake``). The proposal is
what the driver actually did over the next step, ``(v[t+1] - v[t]) / dt`` (the recorded
acceleration at a vehicle's last state), and the recorded lane change, if the vehicle's lane
at t+1 is an adjacent one. Per vehicle and step it keeps the command, the reason, the
smallest barrier value of the vehicle's relations (negative: the recorded state was outside
the safe set) and the recognised and motion-derived contexts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.replay.config import ReplayConfig
from rarl_safe.replay.contexts import MotionLabeller
from rarl_safe.risk import RiskEstimator, load_default_params
from rarl_safe.risk.context import ContextRecogniser
from rarl_safe.risk.recalibration import load_real_calibration
from rarl_safe.shield import (
    FIRST_COME,
    ConflictRelations,
    LaneChangeReason,
    LateralRelations,
    Reason,
    Scene,
    Shield,
)
from scenarios.replay import LaneMap, ReplayScene, Trajectories, replay_scenes
from scenarios.replay.scene import lane_order

FloatArray = NDArray[np.float64]
#: Reasons that count as an intervention (a clip to the actuation interval does not: human
#: accelerations beyond a controlled vehicle's limits are a modelling gap, not a hazard).
SAFETY_REASONS = (Reason.BARRIER, Reason.RECOVERING, Reason.FALLBACK)


@dataclass
class Samples:
    """One entry per (vehicle, step), in replay order."""

    vehicle: list[str]
    segment: list[int]
    step: list[int]
    x_m: list[float]
    y_m: list[float]
    speed_mps: list[float]
    risk: list[float]
    """The statistic the shield took."""
    risk_mean: list[float]
    recorded_mps2: list[float]
    shielded_mps2: list[float]
    lowered_mps2: list[float]
    """Recorded acceleration clipped to the actuation interval minus the shielded command
    (the size of an intervention)."""
    reason: list[int]
    intervened: list[bool]
    barrier_m: list[float]
    """Smallest barrier of the vehicle's relations (nan: none)."""
    gap_m: list[float]
    """Gap of that relation (nan: none)."""
    required_m: list[float]
    lane_change: list[int]
    """Recorded lane change at this step (-1 right, 0 none, +1 left)."""
    lane_change_refused: list[bool]
    context: list[int]
    derived_context: list[int]

    @classmethod
    def empty(cls) -> Samples:
        return cls(*([] for _ in dataclasses.fields(cls)))


def _next_speed(t: Trajectories) -> FloatArray:
    """(S,) speed at the vehicle's next state when it is one step later, else nan."""
    order = np.lexsort((t.step, np.asarray(t.vehicle_id), t.segments))
    ids = np.asarray(t.vehicle_id)[order]
    follows = (ids[1:] == ids[:-1]) & (np.diff(t.step[order]) == 1)
    out = np.full(t.n_rows, np.nan)
    out[order[:-1][follows]] = t.speed_mps[order[1:][follows]]
    return out


def _next_lane(t: Trajectories) -> list[str]:
    order = np.lexsort((t.step, np.asarray(t.vehicle_id), t.segments))
    ids = np.asarray(t.vehicle_id)[order]
    follows = (ids[1:] == ids[:-1]) & (np.diff(t.step[order]) == 1)
    out = [""] * t.n_rows
    for a, b in zip(order[:-1][follows].tolist(), order[1:][follows].tolist(), strict=True):
        out[a] = t.lane[b]
    return out


def shield_scene(scene: ReplayScene, ego: int) -> Scene:
    """The shield's scene of one recorded step with vehicle ``ego`` controlled."""
    n = len(scene.ids)
    controlled = np.zeros(n, dtype=bool)
    controlled[ego] = True
    lateral = LateralRelations(scene.lat_pairs, scene.lat_side, scene.lat_role,
                               scene.lat_gap_m, scene.lane_change_allowed)
    conflicts = ConflictRelations(scene.conflict_pairs, scene.conflict_entry_m,
                                  np.maximum(scene.conflict_exit_m, scene.conflict_entry_m),
                                  np.full(scene.conflict_pairs.shape[0], FIRST_COME))
    return Scene(scene.speed_mps, controlled, scene.pairs, scene.gap_m, scene.ids, lateral,
                 conflicts)


def replay(t: Trajectories, lane_map: LaneMap | None, cfg: ReplayConfig,
           progress: Callable[[int], None] | None = None,
           ) -> tuple[Samples, list[ReplayScene], dict[str, Any]]:
    """Run the recording; the samples, the scenes (for plots) and counts of what was skipped.
    ``progress(1)`` after each recorded step."""
    shield = Shield(replace(cfg.shield, dt_s=t.dt_s))
    est = RiskEstimator(load_default_params(), np.random.default_rng(cfg.seed), cfg.risk)
    recalibrate = load_real_calibration().apply if cfg.calibration == "real" else None
    recogniser = ContextRecogniser(dt_s=t.dt_s)
    urban = "urban" in t.scenario_type or "intersection" in t.scenario_type
    freeway = t.scenario_type.startswith("freeway")
    highway = freeway or t.scenario_type == "highway"
    labeller = MotionLabeller(t.dt_s, lane_map, urban, freeway, highway)
    nxt_speed, nxt_lane = _next_speed(t), _next_lane(t)
    numbers = lane_order(set(t.lane))
    row_of = {(int(s), v, int(st)): k for k, (s, v, st) in enumerate(
        zip(t.segments.tolist(), t.vehicle_id, t.step.tolist(), strict=True))}
    out = Samples.empty()
    scenes: list[ReplayScene] = []
    for scene in replay_scenes(t, lane_map):
        scenes.append(scene)
        post = est.update(scene)
        if recalibrate is not None:
            post = recalibrate(post)
        risk = np.clip(post.statistic(cfg.risk_statistic), 0.0, 1.0)
        context = np.argmax(recogniser.update(scene), axis=1)
        derived = labeller.update(scene)
        for i, vid in enumerate(scene.ids):
            row = row_of[(scene.segment, vid, scene.step)]
            applied = ((nxt_speed[row] - scene.speed_mps[i]) / t.dt_s
                       if np.isfinite(nxt_speed[row]) else float(scene.accel_mps2[i]))
            change = 0
            lane_now, lane_next = scene.lane[i], nxt_lane[row]
            if lane_now and lane_next and lane_next != lane_now:
                if lane_map is not None:
                    change = lane_map.side_of(lane_now, lane_next)
                elif lane_now in numbers and lane_next in numbers:
                    step_across = numbers[lane_next] - numbers[lane_now]
                    change = step_across if abs(step_across) == 1 else 0
            proposal = np.zeros(len(scene.ids))
            proposal[i] = applied
            lanes = np.zeros(len(scene.ids), dtype=np.int64)
            lanes[i] = change
            res = shield.filter(shield_scene(scene, i), accel_mps2=proposal, risk=risk,
                                lane_change=lanes if change else None)
            mine = np.flatnonzero(res.scene.pairs[:, 0] == i)
            barrier = res.barrier_m[mine] if mine.size else np.zeros(0)
            k = int(mine[np.nanargmin(barrier)]) if barrier.size and np.isfinite(
                barrier).any() else -1
            reason = int(res.reason[i])
            refused = bool(change) and int(res.lane_change_reason[i]) >= LaneChangeReason.ROAD
            lowered = float(res.clipped_mps2[i] - res.accel_mps2[i])
            out.vehicle.append(vid)
            out.segment.append(scene.segment)
            out.step.append(scene.step)
            out.x_m.append(float(scene.centre_m[i, 0]))
            out.y_m.append(float(scene.centre_m[i, 1]))
            out.speed_mps.append(float(scene.speed_mps[i]))
            out.risk.append(float(risk[i]))
            out.risk_mean.append(float(post.mean[i]))
            out.recorded_mps2.append(float(applied))
            out.shielded_mps2.append(float(res.accel_mps2[i]))
            out.lowered_mps2.append(lowered)
            out.reason.append(reason)
            out.intervened.append(bool(reason in SAFETY_REASONS
                                       and lowered > cfg.intervention_tol_mps2) or refused)
            out.barrier_m.append(float(res.barrier_m[k]) if k >= 0 else float("nan"))
            out.gap_m.append(float(res.scene.gap_m[k]) if k >= 0 else float("nan"))
            out.required_m.append(float(res.required_gap_m[k]) if k >= 0 else float("nan"))
            out.lane_change.append(int(change))
            out.lane_change_refused.append(refused)
            out.context.append(int(context[i]))
            out.derived_context.append(int(derived[i]))
        if progress is not None:
            progress(1)
    return out, scenes, {
        "dropped_rows": dict(t.dropped),
        "recorded_leader_absent": sum(sc.recorded_leader_absent for sc in scenes),
        "recorded_leader_behind": sum(sc.recorded_leader_behind for sc in scenes)}

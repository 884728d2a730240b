"""Configurations at the edges of the declared ranges, and closed-loop checks to run there.

``edge_configs`` builds, for one entry of ``rarl_safe.shield.ranges.FIELD_RANGES``, the
configuration with that field at the lower and at the upper end of its accepted range (the
other fields at their defaults, raised where a range depends on the field: e.g. the conflict
acceleration follows accel_max_mps2). The checks drive the real shield with the exact
kinematics and assert what the lemmas promise: from a safe start, with the risk held, every
barrier stays non-negative, every gap positive, every answer inside its rows; a conflict zone
is never held by both vehicles; an admitted lane change keeps its barrier over the manoeuvre.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from rarl_safe.shield import ConflictRelations, LateralRelations, Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import barrier_m, required_gap_m, step_exact
from rarl_safe.shield.config import RiskSchedule, SensingBounds
from rarl_safe.shield.ranges import DERIVED, FieldRange

#: Simulated time of each closed loop [s] (long enough to stop from 20 m/s at 2 m/s^2).
HORIZON_S = 16.0
#: Slack of the checks for floating-point rounding of the shield's numpy code.
ROUND = 1e-7


def edge_value(entry: FieldRange, side: str, base: ShieldConfig | None = None) -> Any:
    """The field's value at the lower (``side="low"``) or upper end of its range."""
    base = base or ShieldConfig()
    if side == "low":
        x = float(entry.low) if entry.low is not None else -math.inf
        if entry.at_least is not None:
            x = max(x, DERIVED[entry.at_least](base))
    else:
        x = float(entry.high) if entry.high is not None else math.inf
    if entry.kind == "int":
        return int(x)
    return (x, x) if entry.kind == "pair" else x


def outside_value(entry: FieldRange, side: str) -> Any:
    """A value just outside the range at that end."""
    x = edge_value(entry, side)
    edge = x[0] if isinstance(x, tuple) else x
    if entry.kind == "int":
        return edge - 1 if side == "low" else edge + 1
    step = max(abs(edge) * 1e-3, 1e-12)
    out = edge - step if side == "low" else edge + step
    return (out, out) if entry.kind == "pair" else out


def with_field(entry: FieldRange, value: Any) -> ShieldConfig:
    """The default configuration with one field set (validated), dependents made consistent."""
    if entry.owner == "RiskSchedule":
        return ShieldConfig(risk=RiskSchedule(**{entry.name: value}))
    if entry.owner == "SensingBounds":
        return ShieldConfig(sensing=SensingBounds(**{entry.name: value}))
    overrides: dict[str, Any] = {entry.name: value}
    # Ranges that depend on this field (conflict_other_accel >= accel_max, ...) follow it.
    probe = _unchecked_replace(ShieldConfig(), overrides)
    if entry.name == "accel_max_mps2":
        overrides["conflict_other_accel_mps2"] = max(3.0, DERIVED["accel_max_mps2"](probe))
    if entry.name == "check_tol_mps2":
        overrides["repair_tol_mps2"] = max(1e-4, float(value))
    if entry.name == "dt_s":
        tau = ShieldConfig().risk.response_time_s
        low = max(tau[0], DERIVED["dt_s / 2"](probe))
        overrides["risk"] = RiskSchedule(response_time_s=(low, max(low, tau[1])))
    return ShieldConfig(**overrides)


def _unchecked_replace(cfg: ShieldConfig, overrides: dict[str, Any]) -> Any:
    from rarl_safe.verify.unchecked import unchecked_config

    values = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)}
    return unchecked_config(**{**values, **overrides})


def _steps(cfg: ShieldConfig) -> int:
    # at most 800 steps: 8 s at the smallest dt (stopping from 20 m/s at 6 m/s^2 takes 3.3 s)
    return min(math.ceil(HORIZON_S / cfg.dt_s), 800)


def _check_answer(out: Any, cfg: ShieldConfig, where: str) -> None:
    rows = out.rowset.rows if out.rowset is not None else None
    if rows is not None and rows.size:
        worst = float(rows.violation(out.accel_mps2).max())
        assert worst <= cfg.check_tol_mps2 + ROUND, f"{where}: a row is missed by {worst}"


def follow_closed_loop(cfg: ShieldConfig, risk: float, leader: str) -> None:
    """A controlled follower proposing full throttle behind a stopped obstacle
    (``leader="obstacle"``) or a human leader braking at B_L to a standstill
    (``leader="human"``), or two controlled followers in a chain behind that human
    (``leader="chain"``, joint rows): barriers >= 0 and gaps > 0 at every step."""
    v0 = min(20.0, cfg.speed_max_mps)
    n_ctrl = 2 if leader == "chain" else 1
    speeds = [v0] * n_ctrl + ([] if leader == "obstacle" else [v0])
    n = len(speeds)
    human = n - 1 if leader != "obstacle" else -1
    # vehicle k follows k + 1; the last controlled one follows the human or the obstacle
    pairs = [[k, k + 1] for k in range(n_ctrl - 1)] + [[n_ctrl - 1, human]]
    u_of = [speeds[p[1]] if p[1] >= 0 else 0.0 for p in pairs]
    gaps = [float(required_gap_m(v0, u, risk, cfg)) + 1.0 for u in u_of]
    controlled = [True] * n_ctrl + ([] if human < 0 else [False])
    r = np.full(n, risk)
    shield = Shield(cfg)
    for step in range(_steps(cfg)):
        scene = Scene(speed_mps=speeds, controlled=controlled, pairs=pairs, gap_m=gaps)
        out = shield.filter(scene, accel_mps2=np.full(n, cfg.accel_max_mps2), risk=r)
        where = f"{leader} loop, risk {risk}, step {step}"
        _check_answer(out, cfg, where)
        accel = out.accel_mps2.copy()
        if human >= 0:
            accel[human] = -cfg.leader_brake
        moved = []
        new_speeds = []
        for k in range(n):
            v, d = step_exact(speeds[k], accel[k], cfg.dt_s)
            new_speeds.append(float(v))
            moved.append(float(d))
        gaps = [
            g + (moved[p[1]] if p[1] >= 0 else 0.0) - moved[p[0]]
            for g, p in zip(gaps, pairs, strict=True)
        ]
        speeds = new_speeds
        for g, p in zip(gaps, pairs, strict=True):
            u = speeds[p[1]] if p[1] >= 0 else 0.0
            h = float(barrier_m(g, speeds[p[0]], u, risk, cfg))
            assert g > 0.0, f"{where}: collision, gap {g}"
            assert h >= -ROUND, f"{where}: barrier {h} < 0 of relation {p}"


def conflict_closed_loop(cfg: ShieldConfig, other_entry_m: float) -> list[int]:
    """A controlled vehicle (full throttle) and a human with priority that accelerates towards
    the zone at the assumed conflict_other_accel_mps2: never both inside the zone. Returns
    the order in which they entered it (0: the controlled one)."""
    zone_m, length_m = 10.0, 5.0
    pos = [-40.0, -other_entry_m]  # front positions; the zone is [0, zone] on both paths
    speeds = [min(10.0, cfg.speed_max_mps)] * 2
    shield = Shield(cfg)
    order = []
    for step in range(_steps(cfg)):
        entry = [-p for p in pos]
        exit_ = [zone_m + length_m - p for p in pos]
        # once the human's rear has left the zone, the relation is over (the bridge drops it)
        live = exit_[1] > 0.0
        conflicts = ConflictRelations([[0, 1]] if live else np.zeros((0, 2)),
                                      [entry] if live else np.zeros((0, 2)),
                                      [exit_] if live else np.zeros((0, 2)), [1] if live else [])
        scene = Scene(
            speed_mps=speeds, controlled=[True, False], pairs=np.zeros((0, 2)), gap_m=[],
            conflicts=conflicts,
        )
        out = shield.filter(scene, accel_mps2=np.array([cfg.accel_max_mps2, 0.0]),
                            risk=np.array([0.0, 0.0]))
        inside = [e <= 0.0 < x for e, x in zip(entry, exit_, strict=True)]
        assert not all(inside), f"conflict loop (other at {other_entry_m} m), step {step}: both in"
        order += [k for k in (0, 1) if inside[k] and k not in order]
        accel = [float(out.accel_mps2[0]), cfg.conflict_other_accel_mps2]
        for k in range(2):
            v, d = step_exact(speeds[k], accel[k], cfg.dt_s)
            speeds[k], pos[k] = min(float(v), cfg.speed_max_mps), pos[k] + float(d)
    return order


def lane_change_manoeuvre(cfg: ShieldConfig) -> int:
    """An ego proposing a change behind a slower target-lane leader at many gaps: every
    admitted change keeps the barrier >= 0 over the whole manoeuvre, ego on its command and
    the leader at constant speed. Returns how many were admitted."""
    v0 = min(20.0, cfg.speed_max_mps)
    u = 0.8 * v0
    admitted = 0
    for gap in np.linspace(1.0, 150.0, 40):
        lateral = LateralRelations(
            pairs=[[0, 1]], side=[1], role=[1], gap_m=[gap], allowed=[(True, True)] * 2
        )
        scene = Scene([v0, u], [True, False], np.zeros((0, 2)), [], lateral=lateral)
        out = Shield(cfg).filter(
            scene, accel_mps2=np.array([0.0, 0.0]), risk=np.array([0.0, 0.0]),
            lane_change=np.array([1, 0]),
        )
        assert out.lanes is not None
        if out.lanes.admitted[0] != 1:
            continue
        admitted += 1
        a = float(out.clipped_mps2[0])  # admission assumes the ego on its clipped proposal
        t = np.linspace(0.0, cfg.lane_change_duration_s, 200)  # finer than the shield samples
        v_t = np.clip(v0 + a * t, 0.0, None)
        x_t = np.where(v0 + a * t >= 0.0, v0 * t + 0.5 * a * t * t, v0 * v0 / max(-2 * a, 1e-12))
        h_t = barrier_m(gap + u * t - x_t, v_t, u, 0.0, cfg)
        assert float(np.min(h_t)) >= -ROUND, f"admitted change at gap {gap}: barrier {h_t.min()}"
    return admitted

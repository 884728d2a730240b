"""Delay and measurement-error compensation: the scene the shield can vouch for.

The shield's readings are old (V2V latency, radar refresh) and off (radar accuracy), within
:class:`rarl_safe.shield.config.SensingBounds`. The compensator turns them into a *virtual*
scene that is never better than the truth, and the unchanged rows are built on it
(docs/shield_delay.md has the construction and the proof, ``rarl-safe verify`` the lemmas):

- **ego** (a controlled follower): an upper bound ``v_up`` of its speed now, from its own
  reading plus the speed error, predicted over the reading's age through its own past
  commands (it knows them; ``step_exact`` is monotone in the speed);
- **ages**: each reading's age (its time stamp) is used as given up to the configured
  bound for its kind (controlled: ``max_delay_s``, human or obstacle: ``human_max_delay_s``);
  an older reading is taken as the bound old, so beyond the bounds nothing is guaranteed;
- **leader**: a virtual human leader that brakes at ``B_L`` from the lower end of the
  measured state (gap less the gap error, speed less the speed error) over the reading's age;
  every real leader action ``>= -B_L`` stays ahead of it at every later time, in position and
  in stopping point;
- **gap**: the virtual leader's position minus an upper bound of the ego's travel since the
  reading (the recorded ``v_up`` and commands of those steps).

Every relation with a controlled follower gets its own virtual (uncontrolled) leader, so a
controlled leader is treated as a human one: its plan is not trusted over the delay. A
relation whose virtual gap is negative forces its follower to maximum braking (``forced``),
which never lowers the true barrier. Lane changes are not admitted while compensating (their
target-lane readings are not compensated); conflict relations pass through with the egos'
speed upper bounds.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rarl_safe.shield import barrier
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.lateral import LateralRelations
from rarl_safe.shield.result import ShieldResult
from rarl_safe.shield.scene import Scene
from rarl_safe.shield.shield import Shield

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


def worst_travel_m(speed_mps: ArrayLike, horizon_s: ArrayLike, brake_mps2: float) -> FloatArray:
    """W(u, T): distance covered in ``T`` seconds braking at ``brake_mps2`` from ``u`` (stopping
    at zero), the least any action ``>= -brake`` covers."""
    u = np.asarray(speed_mps, dtype=float)
    t = np.asarray(horizon_s, dtype=float)
    stops = u < brake_mps2 * t
    return np.where(stops, u * u / (2.0 * brake_mps2), u * t - 0.5 * brake_mps2 * t * t)


@dataclass(frozen=True)
class SensedScene:
    """What the shield sees: a scene of readings, each with its age in control steps.

    ``scene.speed_mps`` holds each vehicle's speed reading, ``scene.gap_m`` each relation's gap
    reading; ``leader_speed_mps`` the leader's speed read together with the gap (0 for an
    obstacle). ``scene.vehicle_ids`` must name the vehicles (the ego's command history is kept
    by name).
    """

    scene: Scene
    speed_age_steps: IntArray
    """(N,) age of each vehicle's speed reading [steps]."""
    gap_age_steps: IntArray
    """(M,) age of each relation's gap and leader-speed reading [steps]."""
    leader_speed_mps: FloatArray
    """(M,) the leader's speed reading taken with the gap [m/s]."""

    def __post_init__(self) -> None:
        n, m = self.scene.n_vehicles, self.scene.n_pairs
        if self.scene.vehicle_ids is None:
            raise ValueError("SensedScene.scene needs vehicle_ids (the command history is by name)")
        for name, arr, size in (
            ("speed_age_steps", self.speed_age_steps, n),
            ("gap_age_steps", self.gap_age_steps, m),
            ("leader_speed_mps", self.leader_speed_mps, m),
        ):
            if np.shape(arr) != (size,):
                raise ValueError(
                    f"SensedScene.{name} must have shape ({size},), got {np.shape(arr)}")
        for name, arr in (("speed_age_steps", self.speed_age_steps),
                          ("gap_age_steps", self.gap_age_steps)):
            if arr.size and int(np.min(arr)) < 0:
                i = int(np.argmin(arr))
                raise ValueError(f"SensedScene.{name}[{i}] = {int(arr[i])} must be >= 0")
        bad = ~np.isfinite(self.leader_speed_mps) | (self.leader_speed_mps < 0.0)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise ValueError(f"SensedScene.leader_speed_mps[{k}] = "
                             f"{float(self.leader_speed_mps[k])} must be finite and >= 0")


@dataclass(frozen=True)
class Compensated:
    """The virtual scene and what maps it back to the real vehicles."""

    scene: Scene
    """N real vehicles (controlled ones at their speed upper bound) then one virtual human
    leader per vehicle relation with a controlled follower."""
    speed_upper_mps: FloatArray
    """(N,) upper bound of each vehicle's speed now [m/s]."""
    forced: BoolArray
    """(N,) controlled vehicles with a negative virtual gap: maximum braking."""


class DelayCompensator:
    """Builds the virtual scene from readings and keeps each ego's command history.

    One per episode (vehicle names are reused across episodes: :meth:`reset`). Call
    :meth:`filter` once per step, or :meth:`virtual_scene`, the shield, then :meth:`record`.
    """

    def __init__(self, cfg: ShieldConfig) -> None:
        self.cfg = cfg
        bounds = cfg.sensing
        self._keep = max(bounds.delay_steps(cfg.dt_s, True), bounds.delay_steps(cfg.dt_s, False))
        self._history: dict[str, deque[tuple[float, float]]] = {}
        self._pending: dict[str, float] = {}

    def reset(self) -> None:
        """Forget every command history (a new episode)."""
        self._history.clear()
        self._pending.clear()

    def _speed_upper(self, name: str, reading: float, age: int) -> float:
        cfg = self.cfg
        past = self._history.get(name, ())
        cmds = [a for _, a in list(past)[len(past) - min(age, len(past)):]]
        # Steps before the history began: the largest command (an upper bound, step is monotone).
        cmds = [cfg.accel_max_mps2] * (age - len(cmds)) + cmds
        v = np.asarray(reading + cfg.sensing.speed_error_mps)
        for a in cmds:
            v, _ = barrier.step_exact(v, a, cfg.dt_s)
        return float(v)

    def _travel_upper(self, name: str, steps: int, speed_now: float) -> float:
        """Upper bound of the ego's travel over the last ``steps`` steps [m]."""
        cfg = self.cfg
        past = list(self._history.get(name, ()))[-steps:] if steps else []
        missing = steps - len(past)
        total = missing * max(cfg.speed_max_mps, speed_now) * cfg.dt_s  # before the history
        for v_up, a in past:
            total += float(barrier.step_exact(v_up, a, cfg.dt_s)[1])
        return total

    def virtual_scene(self, sensed: SensedScene) -> Compensated:
        """The virtual scene (module docstring) for this step's readings."""
        cfg = self.cfg
        bounds = cfg.sensing
        obs = sensed.scene
        names = obs.vehicle_ids
        assert names is not None  # checked by SensedScene
        n = obs.n_vehicles
        ctrl = obs.controlled
        # Ages are trusted up to the bounds only: an older reading is taken as the bound old
        # (the guarantee assumes the bounds; beyond them it is void, as the benchmark shows).
        k_c, k_h = bounds.delay_steps(cfg.dt_s, False), bounds.delay_steps(cfg.dt_s, True)
        upper = obs.speed_mps + bounds.speed_error_mps
        self._pending = {}
        for i in np.flatnonzero(ctrl).tolist():
            upper[i] = self._speed_upper(names[i], float(obs.speed_mps[i]),
                                         min(int(sensed.speed_age_steps[i]), k_c))
            self._pending[names[i]] = float(upper[i])
        follower, leader = obs.pairs[:, 0], obs.pairs[:, 1]
        keep = np.flatnonzero(ctrl[follower])
        f, lead = follower[keep], leader[keep]
        lead_ctrl = np.concatenate([ctrl, [False]])[lead]  # index -1 (obstacle) reads False
        age = np.minimum(sensed.gap_age_steps[keep], np.where(lead_ctrl, k_c, k_h))
        horizon = age * cfg.dt_s
        is_vehicle = lead >= 0
        u_read = sensed.leader_speed_mps[keep]
        u_lo = np.where(is_vehicle, np.maximum(u_read - bounds.speed_error_mps, 0.0), 0.0)
        travel = np.array([self._travel_upper(names[i], int(j), float(upper[i]))
                           for i, j in zip(f.tolist(), age.tolist(), strict=True)])
        gap = (obs.gap_m[keep] - bounds.gap_error_m
               + worst_travel_m(u_lo, horizon, cfg.leader_brake) - travel)
        u_virtual = np.maximum(u_lo - cfg.leader_brake * horizon, 0.0)
        forced = np.zeros(n, dtype=bool)
        forced[f[gap < 0.0]] = True
        veh = np.flatnonzero(is_vehicle)
        virtual_leader = np.full(keep.size, -1, dtype=np.int64)
        virtual_leader[veh] = n + np.arange(veh.size)
        speed = np.concatenate([upper, u_virtual[veh]])
        mask = np.concatenate([ctrl, np.zeros(veh.size, dtype=bool)])
        ids = (*names, *(f"virtual:{names[f[k]]}->{names[lead[k]]}" for k in veh.tolist()))
        scene = Scene(
            speed, mask, np.stack([f, virtual_leader], axis=1), np.maximum(gap, 0.0), ids,
            LateralRelations.none(n + veh.size), obs.conflicts,
        )
        return Compensated(scene=scene, speed_upper_mps=upper, forced=forced)

    def record(self, vehicle_ids: tuple[str, ...], controlled: BoolArray,
               accel_mps2: FloatArray) -> None:
        """Store this step's speed upper bound and command of every controlled vehicle; drop
        the histories of vehicles no longer controlled."""
        present = set()
        for i in np.flatnonzero(controlled).tolist():
            name = vehicle_ids[i]
            present.add(name)
            hist = self._history.setdefault(name, deque(maxlen=max(self._keep, 1)))
            hist.append((self._pending.get(name, np.inf), float(accel_mps2[i])))
        for name in list(self._history):
            if name not in present:
                del self._history[name]

    def filter(self, shield: Shield, sensed: SensedScene, *, accel_mps2: ArrayLike,
               risk: ArrayLike, lane_change: ArrayLike | None = None
               ) -> tuple[FloatArray, IntArray, ShieldResult]:
        """Safe (accel, lane change) for the real vehicles of ``sensed`` and the shield's result
        on the virtual scene; records the commands. With ``compensate=False`` the readings go
        to the shield as if exact and current (the unsound shield, for comparison)."""
        obs = sensed.scene
        n = obs.n_vehicles
        names = obs.vehicle_ids
        assert names is not None
        accel = np.asarray(accel_mps2, dtype=float)
        risk_v = np.asarray(risk, dtype=float)
        if not self.cfg.sensing.compensate:
            self._pending = {}
            out = shield.filter(obs, accel_mps2=accel, risk=risk_v, lane_change=lane_change)
            safe, lc = out.accel_mps2, np.asarray(out.lane_change, dtype=np.int64)
        else:
            comp = self.virtual_scene(sensed)
            extra = comp.scene.n_vehicles - n
            out = shield.filter(comp.scene, accel_mps2=np.concatenate([accel, np.zeros(extra)]),
                                risk=np.concatenate([risk_v, np.zeros(extra)]))
            a_lo, _ = barrier.actuation_interval(comp.speed_upper_mps, self.cfg)
            safe = np.where(comp.forced, a_lo, out.accel_mps2[:n])
            safe = np.where(obs.controlled, safe, 0.0)
            lc = np.zeros(n, dtype=np.int64)
        self.record(names, obs.controlled, safe)
        return safe, lc, out

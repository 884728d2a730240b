"""Delayed and noisy readings in the SUMO closed loop (docs/shield_delay.md).

:class:`SensingModel` is what the world does to the shield's and the policy's readings: each
step it keeps the adapted shield scene, and gives the shield a :class:`SensedScene` whose
speeds and relations (gap, leader speed) are those of ``delay_s`` (controlled leaders and own
speeds, V2V) or ``human_delay_s`` (human leaders and obstacles, radar) ago, each perturbed
uniformly within its error; the policy sees the current bridge scene with its speeds, gaps and
accelerations perturbed the same way. The true delays and errors may exceed the shield's
:class:`rarl_safe.shield.config.SensingBounds`: that is how the benchmark shows the bounds
matter. All randomness comes from the one generator passed in.

The readings carry their true age (their time stamp); the compensator trusts an age only up
to its bound. A vehicle younger than the delay is seen from its first step on.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield import Scene
from rarl_safe.shield.delay import SensedScene
from scenarios.sumo.scene import Scene as BridgeScene

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SensingNoise:
    """The true delays and errors of the readings (uniform errors in [-error, +error])."""

    delay_s: float = 0.0
    """Age of own speeds and of relations to controlled leaders [s] (V2V)."""
    human_delay_s: float = 0.0
    """Age of relations to human leaders and to obstacles [s] (radar)."""
    gap_error_m: float = 0.0
    """Largest error of a gap reading [m]."""
    speed_error_mps: float = 0.0
    """Largest error of a speed reading [m/s]."""
    accel_error_mps2: float = 0.0
    """Largest error of an acceleration the policy reads [m/s^2] (the shield reads none)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                math.isfinite(value) and value >= 0.0
            ):
                raise ValueError(f"SensingNoise.{f.name} must be a finite number >= 0, "
                                 f"got {value!r}")

    @property
    def active(self) -> bool:
        """Any delay or error at all."""
        return any(getattr(self, f.name) > 0.0 for f in dataclasses.fields(self))


_Rows = dict[str, list[tuple[str | None, float, float, bool]]]


def _rows_by_follower(scene: Scene) -> _Rows:
    """follower name -> [(leader name or None for an obstacle, gap, leader speed, leader
    controlled)] of one snapshot."""
    names = scene.vehicle_ids
    assert names is not None
    out: _Rows = {}
    speed, ctrl = scene.speed_mps, scene.controlled
    for (f, lead), gap in zip(scene.pairs.tolist(), scene.gap_m.tolist(), strict=True):
        row = (None, gap, 0.0, False) if lead < 0 else (names[lead], gap, float(speed[lead]),
                                                         bool(ctrl[lead]))
        out.setdefault(names[f], []).append(row)
    return out


class SensingModel:
    """Delays and perturbs readings (module docstring); one per episode, :meth:`reset`."""

    def __init__(self, noise: SensingNoise, dt_s: float, rng: np.random.Generator) -> None:
        self.noise = noise
        self.rng = rng
        self.k_c = math.ceil(noise.delay_s / dt_s - 1e-9)
        self.k_h = math.ceil(noise.human_delay_s / dt_s - 1e-9)
        self._past: deque[tuple[dict[str, int], FloatArray, _Rows]] = deque(
            maxlen=max(self.k_c, self.k_h) + 1)

    @property
    def snapshots(self) -> int:
        """How many past scenes are kept now (at most the larger delay in steps + 1)."""
        return len(self._past)

    def reset(self, rng: np.random.Generator | None = None) -> None:
        """Forget the kept snapshots (a new episode)."""
        if rng is not None:
            self.rng = rng
        self._past.clear()

    def _uniform(self, bound: float, size: int) -> FloatArray:
        return self.rng.uniform(-bound, bound, size) if bound > 0.0 else np.zeros(size)

    def _snapshot(self, name: str, k: int) -> tuple[int, int]:
        """(age, index into the kept snapshots) of the oldest snapshot at most ``k`` steps old
        that knows vehicle ``name`` (age 0: this step)."""
        newest = len(self._past) - 1
        for age in range(min(k, newest), 0, -1):
            if name in self._past[newest - age][0]:
                return age, newest - age
        return 0, newest

    def sense(self, scene: Scene) -> SensedScene:
        """This step's readings of the adapted shield scene (which needs vehicle names)."""
        names = scene.vehicle_ids
        if names is None:
            raise ValueError("SensingModel.sense needs a scene with vehicle_ids")
        self._past.append(({n: i for i, n in enumerate(names)}, scene.speed_mps.copy(),
                           _rows_by_follower(scene)))
        n, noise = scene.n_vehicles, self.noise
        present = {name: i for i, name in enumerate(names)}
        speed = np.empty(n)
        speed_age = np.zeros(n, dtype=np.int64)
        for i, name in enumerate(names):
            age, k = self._snapshot(name, self.k_c if scene.controlled[i] else self.k_h)
            index, speeds, _ = self._past[k]
            speed[i], speed_age[i] = speeds[index[name]], age
        speed = np.maximum(speed + self._uniform(noise.speed_error_mps, n), 0.0)
        pairs: list[tuple[int, int]] = []
        gaps: list[float] = []
        lead_speed: list[float] = []
        ages: list[int] = []
        for i in np.flatnonzero(scene.controlled).tolist():
            name = names[i]
            for controlled_leader, k_max in ((True, self.k_c), (False, self.k_h)):
                age, k = self._snapshot(name, k_max)
                for lead, gap, u, lead_ctrl in self._past[k][2].get(name, ()):
                    if lead_ctrl != controlled_leader or (lead is not None
                                                          and lead not in present):
                        continue
                    pairs.append((i, -1 if lead is None else present[lead]))
                    gaps.append(gap)
                    lead_speed.append(u)
                    ages.append(age)
        m = len(pairs)
        gap_arr = np.maximum(np.asarray(gaps, dtype=float)
                             + self._uniform(noise.gap_error_m, m), 0.0)
        lead_arr = np.asarray(lead_speed, dtype=float)
        is_vehicle = np.array([p[1] >= 0 for p in pairs], dtype=bool)
        lead_arr = np.where(is_vehicle, np.maximum(
            lead_arr + self._uniform(noise.speed_error_mps, m), 0.0), 0.0)
        observed = Scene(speed, scene.controlled, np.asarray(pairs, dtype=np.int64).reshape(-1, 2),
                         gap_arr, names, scene.lateral, scene.conflicts)
        return SensedScene(observed, speed_age, np.asarray(ages, dtype=np.int64), lead_arr)

    def policy_view(self, scene: BridgeScene) -> BridgeScene:
        """The bridge scene with speeds, gaps and accelerations perturbed (what a policy reads)."""
        noise = self.noise
        if not (noise.speed_error_mps or noise.gap_error_m or noise.accel_error_mps2):
            return scene
        changes: dict[str, Any] = {
            "speed_mps": np.maximum(scene.speed_mps + self._uniform(noise.speed_error_mps,
                                                                    scene.n), 0.0),
            "gap_m": np.maximum(scene.gap_m + self._uniform(noise.gap_error_m,
                                                            len(scene.gap_m)), 0.0),
            "accel_mps2": scene.accel_mps2 + self._uniform(noise.accel_error_mps2, scene.n),
        }
        return dataclasses.replace(scene, **changes)

"""A closed-form platoon world: a human leader and shielded followers on one lane.

Used by ``rarl-safe shield-demo`` and by the closed-loop tests. Kinematics are
exact (constant acceleration per step, stop at zero speed), the same model the
shield assumes. The leader cruises and, at random times drawn from the seeded
generator, brakes at the worst case the shield assumes, then accelerates again.
The followers' proposals come from a deliberately careless controller that
ignores the gap, so every avoided collision is the shield's doing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rarl_safe._config import check_field_types
from rarl_safe.shield import Scene, Shield, ShieldResult
from rarl_safe.shield.barrier import step_exact

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PlatoonConfig:
    """A single-lane platoon behind one uncontrolled leader."""

    followers: int = 5
    """Number of shielded vehicles behind the leader."""
    vehicle_length_m: float = 4.5
    """Length of every vehicle [m]."""
    cruise_speed_mps: float = 25.0
    """Leader's cruising speed and the followers' desired speed [m/s]."""
    initial_gap_m: float = 30.0
    """Initial bumper-to-bumper gap between consecutive vehicles [m]."""
    brake_probability: float = 0.02
    """Per-step probability that the leader starts an emergency stop."""
    brake_steps: tuple[int, int] = (10, 60)
    """Range of the number of steps an emergency stop lasts."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced


@dataclass
class PlatoonWorld:
    """State of the platoon; vehicle 0 is the leader."""

    config: PlatoonConfig
    rng: np.random.Generator
    leader_brake_mps2: float
    accel_max_mps2: float
    position_m: FloatArray = field(init=False)
    speed_mps: FloatArray = field(init=False)
    _brake_left: int = 0

    def __post_init__(self) -> None:
        cfg = self.config
        n = cfg.followers + 1
        spacing = cfg.initial_gap_m + cfg.vehicle_length_m
        self.position_m = -spacing * np.arange(n, dtype=float)
        self.speed_mps = np.full(n, cfg.cruise_speed_mps)

    def scene(self) -> Scene:
        """The shield's view: followers i controlled, each following i - 1."""
        n = self.speed_mps.shape[0]
        follower = np.arange(1, n)
        gap = (
            self.position_m[follower - 1] - self.position_m[follower] - self.config.vehicle_length_m
        )
        ids = ["human_0"] + [f"av_{i}" for i in range(1, n)]
        return Scene(
            speed_mps=self.speed_mps,
            controlled=np.arange(n) > 0,
            pairs=np.stack([follower, follower - 1], axis=1),
            gap_m=np.maximum(gap, 0.0),
            vehicle_ids=ids,
        )

    def gaps_m(self) -> FloatArray:
        """Bumper-to-bumper gaps of the followers (negative means a collision)."""
        return self.position_m[:-1] - self.position_m[1:] - self.config.vehicle_length_m

    def leader_accel(self) -> float:
        """The leader's acceleration this step: worst-case braking or cruise control."""
        cfg = self.config
        if self._brake_left == 0 and self.rng.random() < cfg.brake_probability:
            self._brake_left = int(self.rng.integers(cfg.brake_steps[0], cfg.brake_steps[1] + 1))
        if self._brake_left > 0:
            self._brake_left -= 1
            return -self.leader_brake_mps2
        return float(np.clip(cfg.cruise_speed_mps - self.speed_mps[0], -1.0, self.accel_max_mps2))

    def careless_proposal(self) -> FloatArray:
        """Followers' proposals: track the desired speed, ignore the gap (IDM free-road term)."""
        v = self.speed_mps
        desired = self.config.cruise_speed_mps * 1.2
        return self.accel_max_mps2 * (1.0 - (v / desired) ** 4)

    def step(self, accel_mps2: FloatArray, dt_s: float) -> None:
        """Advance every vehicle by one step with exact kinematics."""
        v_next, dist = step_exact(self.speed_mps, accel_mps2, dt_s)
        self.position_m = self.position_m + dist
        self.speed_mps = v_next


def proxy_risk(scene: Scene, horizon_s: float = 4.0) -> FloatArray:
    """A simple stand-in risk in [0, 1] from inverse time-to-collision to the leader.

    Only for the demo and tests of the shield; the Bayesian estimator lives in
    ``rarl_safe.risk``.
    """
    risk = np.zeros(scene.n_vehicles)
    closing = scene.speed_mps[scene.pairs[:, 0]] - scene.leader_speed_mps()
    inv_ttc = np.maximum(closing, 0.0) / np.maximum(scene.gap_m, 0.1)
    np.maximum.at(risk, scene.pairs[:, 0], np.clip(inv_ttc * horizon_s, 0.0, 1.0))
    return risk


def run_platoon(
    shield: Shield,
    config: PlatoonConfig,
    steps: int,
    seed: int,
    on_step: Callable[[int, Scene, ShieldResult], None] | None = None,
) -> dict[str, float]:
    """Run the shielded platoon; returns the minimum gap and intervention counts."""
    rng = np.random.default_rng(seed)
    world = PlatoonWorld(
        config, rng, shield.config.leader_brake, accel_max_mps2=shield.config.accel_max_mps2
    )
    min_gap = np.inf
    interventions = fallbacks = 0
    for t in range(steps):
        scene = world.scene()
        out = shield.filter(scene, accel_mps2=world.careless_proposal(), risk=proxy_risk(scene))
        if on_step is not None:
            on_step(t, scene, out)
        accel = out.accel_mps2.copy()
        accel[0] = world.leader_accel()
        world.step(accel, shield.config.dt_s)
        min_gap = min(min_gap, float(world.gaps_m().min()))
        interventions += int(out.intervened.sum())
        fallbacks += int(out.fallback.sum())
    return {
        "min_gap_m": min_gap,
        "interventions": float(interventions),
        "fallbacks": float(fallbacks),
        "steps": float(steps),
    }

"""Closed-loop rollouts of shielded platoons behind adversarial human leaders.

The world is ``rarl_safe.shielded_sumo.platoon.PlatoonWorld`` (exact kinematics, the shield's
own model);
only the leader is replaced by an adversary that brakes at the worst case the shield assumes
(``B_L``), at random times, to a standstill and off again. The followers' proposals ignore
the gap (full throttle with random dips), so every avoided collision is the shield's doing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rarl_safe.shield import Shield
from rarl_safe.shield.barrier import barrier_m, required_gap_m
from rarl_safe.shielded_sumo.platoon import PlatoonConfig, PlatoonWorld, proxy_risk

MODES = ("hard_braking", "stop_and_go", "random")


@dataclass
class AdversarialLeader:
    """A human leader's acceleration, step by step, from a seeded generator."""

    mode: str
    """One of MODES: hard_braking, stop_and_go, random."""
    rng: np.random.Generator
    """The seeded generator of the whole rollout."""
    brake_mps2: float
    """Hardest braking [m/s^2], the shield's assumed worst case B_L."""
    accel_max_mps2: float = 3.0
    """Hardest acceleration of the human [m/s^2]."""
    cruise_mps: float = 25.0
    """Cruising speed between manoeuvres [m/s]."""
    speed_cap_mps: float = 38.0
    """The human never accelerates above this speed [m/s]."""
    dt_s: float = 0.1
    """Step length [s] (the shield's), to stop accelerating at the speed cap."""
    _left: int = 0
    _phase: str = "cruise"
    _burst_mps2: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"unknown adversary mode {self.mode!r}; known: {MODES}")

    def _start(self, phase: str, lo: int, hi: int) -> None:
        self._phase, self._left = phase, int(self.rng.integers(lo, hi + 1))

    def accel(self, speed_mps: float) -> float:
        """This step's command [m/s^2] (kinematics clamp it at zero speed)."""
        if self.mode == "random":
            if self._left == 0:
                # Bursts: mostly full braking or full throttle, sometimes anything between.
                choice = self.rng.random()
                value = (
                    -self.brake_mps2
                    if choice < 0.4
                    else self.accel_max_mps2
                    if choice < 0.7
                    else float(self.rng.uniform(-self.brake_mps2, self.accel_max_mps2))
                )
                self._burst_mps2, self._left = value, int(self.rng.integers(1, 30))
            self._left -= 1
            # Never past the speed cap (reached within the step at most).
            return min(self._burst_mps2, (self.speed_cap_mps - speed_mps) / self.dt_s)
        if self._left <= 0:
            if self.mode == "hard_braking":
                if self.rng.random() < 0.02:
                    self._start("brake", 5, 80)  # a short hard brake, or one to standstill
                else:
                    self._phase, self._left = "cruise", 1
            else:  # stop_and_go
                nxt = {"cruise": "brake", "brake": "wait", "wait": "go", "go": "cruise"}
                self._start(nxt.get(self._phase, "cruise"), 10, 120)
        self._left -= 1
        if self._phase == "brake":
            return -self.brake_mps2
        if self._phase == "wait":
            return -self.brake_mps2 if speed_mps > 0.0 else 0.0
        if self._phase == "go":
            return self.accel_max_mps2 if speed_mps < self.speed_cap_mps else 0.0
        return float(np.clip(self.cruise_mps - speed_mps, -1.0, self.accel_max_mps2))


def rollout(
    shield: Shield, mode: str, *, followers: int, steps: int, seed: int, risk: str = "fixed"
) -> dict[str, float]:
    """Run one platoon; counts collisions (a gap <= 0 behind a shielded follower).

    ``risk="fixed"``: every follower's risk is drawn once in [0, 1] (the lemmas' setting:
    ``barrier_violations`` counts steps that leave the safe set, which invariance forbids);
    ``risk="proxy"``: the inverse-TTC proxy, changing every step (only collisions count).
    """
    if risk not in ("fixed", "proxy"):
        raise ValueError(f"risk must be 'fixed' or 'proxy', got {risk!r}")
    cfg = shield.config
    rng = np.random.default_rng(seed)
    cruise = 25.0
    start_gap = float(required_gap_m(cruise, cruise, 1.0, cfg)) + 1.0  # inside the safe set
    world = PlatoonWorld(
        PlatoonConfig(followers=followers, cruise_speed_mps=cruise, initial_gap_m=start_gap),
        rng,
        cfg.leader_brake,
        accel_max_mps2=cfg.accel_max_mps2,
    )
    leader = AdversarialLeader(mode, rng, cfg.leader_brake, cruise_mps=cruise, dt_s=cfg.dt_s)
    fixed_risk = rng.uniform(0.0, 1.0, followers + 1)
    collisions = barrier_violations = fallbacks = 0
    min_gap = min_barrier = np.inf
    for _ in range(steps):
        scene = world.scene()
        r = fixed_risk if risk == "fixed" else proxy_risk(scene)
        proposal = world.careless_proposal() - rng.uniform(0.0, 2.0, followers + 1) * (
            rng.random(followers + 1) < 0.1
        )
        out = shield.filter(scene, accel_mps2=proposal, risk=r)
        accel = out.accel_mps2.copy()
        accel[0] = leader.accel(float(world.speed_mps[0]))
        world.step(accel, cfg.dt_s)
        gaps = world.gaps_m()
        collisions += int(np.count_nonzero(gaps <= 0.0))
        fallbacks += int(out.fallback.sum())
        min_gap = min(min_gap, float(gaps.min()))
        h = barrier_m(np.maximum(gaps, 0.0), world.speed_mps[1:], world.speed_mps[:-1], r[1:], cfg)
        min_barrier = min(min_barrier, float(h.min()))
        if risk == "fixed":
            barrier_violations += int(np.count_nonzero(h < -1e-9))
    return {
        "vehicle_steps": float(followers * steps),
        "collisions": float(collisions),
        "barrier_violations": float(barrier_violations),
        "min_gap_m": min_gap,
        "min_barrier_m": min_barrier,
        "fallback_steps": float(fallbacks),
    }

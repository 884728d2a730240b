"""A lane of shielded vehicles behind an adversarial human leader, every reading delayed and
perturbed (docs/shield_delay.md): the real barrier the delay compensator keeps.

Vehicle 0 is a human that brakes at ``B_L`` in bursts and accelerates otherwise; the others are
controlled with careless proposals (mostly full throttle), so every avoided violation is the
shield's. Own speeds and controlled leaders' readings are ``k_c`` steps old, human leaders'
``k_h`` steps, each off by a uniform error; ``scale`` multiplies the configured bounds (the
compensator still assumes them), so ``scale > 1`` is outside the guarantee.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import barrier_m, step_exact
from rarl_safe.shield.delay import DelayCompensator, SensedScene


@dataclass(frozen=True)
class LaneOutcome:
    """What one rollout gave."""

    min_barrier_m: float
    """Smallest real barrier over every relation and step [m]."""
    violations: int
    """Relation-steps with a real barrier below -1e-9 m."""
    crashes: int
    """Relation-steps with a real gap <= 0."""


def delayed_lane(cfg: ShieldConfig, seed: int, steps: int, n_ctrl: int = 3,
                 scale: float = 1.0) -> LaneOutcome:
    """One rollout (module docstring); delays and errors ``scale`` times ``cfg.sensing``."""
    rng = np.random.default_rng(seed)
    dt, bounds = cfg.dt_s, cfg.sensing
    k_h = int(np.ceil(bounds.delay_steps(dt, True) * scale))
    k_c = int(np.ceil(bounds.delay_steps(dt, False) * scale))
    e_g, e_v = bounds.gap_error_m * scale, bounds.speed_error_mps * scale
    n = n_ctrl + 1  # vehicle 0 is the human leader
    speed = np.full(n, rng.uniform(5.0, 30.0))
    pos = -np.arange(n) * (speed[0] * 3.0 + 10.0)  # front bumpers, no vehicle length
    risk = rng.uniform(0.0, 1.0, n)
    ctrl = np.arange(n) > 0
    ids = tuple(f"v{i}" for i in range(n))
    shield, comp = Shield(cfg), DelayCompensator(cfg)
    past: list[tuple[np.ndarray, np.ndarray]] = []
    worst, crashes, violations = np.inf, 0, 0
    for _ in range(steps):
        past.append((pos.copy(), speed.copy()))
        age_c, age_h = min(k_c, len(past) - 1), min(k_h, len(past) - 1)
        old_c, old_h = past[-1 - age_c], past[-1 - age_h]
        pairs = np.stack([np.arange(1, n), np.arange(n - 1)], axis=1)
        human = pairs[:, 1] == 0
        src = [old_h if h else old_c for h in human]
        gaps = np.array([s[0][j] - s[0][i] for (i, j), s in zip(pairs, src, strict=True)])
        lead_speed = np.array([s[1][j] for (_, j), s in zip(pairs, src, strict=True)])
        gaps = np.maximum(gaps + rng.uniform(-e_g, e_g, gaps.shape), 0.0)
        lead_speed = np.maximum(lead_speed + rng.uniform(-e_v, e_v, lead_speed.shape), 0.0)
        own = np.maximum(old_c[1] + rng.uniform(-e_v, e_v, n), 0.0)
        scene = Scene(own, ctrl, pairs, gaps, ids)
        sensed = SensedScene(scene, np.full(n, age_c), np.where(human, age_h, age_c),
                             lead_speed)
        # Careless proposals: mostly full throttle, the shield has to hold every follower back.
        proposal = np.where(rng.random(n) < 0.8, cfg.accel_max_mps2,
                            rng.uniform(cfg.accel_min_mps2, cfg.accel_max_mps2, n))
        accel, _, _ = comp.filter(shield, sensed, accel_mps2=proposal, risk=risk)
        # Adversarial human leader: hard braking bursts, full throttle otherwise.
        lead_a = -cfg.leader_brake if rng.random() < 0.3 else rng.uniform(-3.0, 3.0)
        accel[0] = lead_a
        new_speed, travel = step_exact(speed, accel, dt)
        pos = pos + travel
        speed = np.minimum(new_speed, cfg.speed_max_mps + 5.0)
        real_gap = pos[pairs[:, 1]] - pos[pairs[:, 0]]
        crashes += int(np.count_nonzero(real_gap <= 0.0))
        h = barrier_m(real_gap, speed[pairs[:, 0]], speed[pairs[:, 1]], risk[pairs[:, 0]], cfg)
        worst = min(worst, float(h.min()))
        violations += int(np.count_nonzero(h < -1e-9))
    return LaneOutcome(worst, violations, crashes)

"""Closed loop: shielded platoons behind human leaders braking at their worst case."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import Shield, ShieldConfig
from rarl_safe.shielded_sumo.platoon import PlatoonConfig, PlatoonWorld, proxy_risk, run_platoon


@pytest.mark.parametrize("seed", range(6))
def test_no_shielded_vehicle_closes_its_gap(seed: int) -> None:
    shield = Shield(ShieldConfig())
    config = PlatoonConfig(followers=6, initial_gap_m=15.0 + 10.0 * seed, brake_probability=0.03)
    stats = run_platoon(shield, config, steps=600, seed=seed)
    assert stats["min_gap_m"] > 0.0
    assert stats["interventions"] > 0, "the careless controller must need the shield"
    assert stats["fallbacks"] == 0.0


def test_without_shield_the_careless_platoon_collides() -> None:
    """The scenario is a real test: the same controller crashes when unshielded."""
    world = PlatoonWorld(
        PlatoonConfig(followers=6, initial_gap_m=15.0),
        np.random.default_rng(0),
        leader_brake_mps2=8.0,
        accel_max_mps2=2.5,
    )
    crashed = False
    for _ in range(600):
        accel = world.careless_proposal()
        accel[0] = world.leader_accel()
        world.step(accel, 0.1)
        crashed |= bool(world.gaps_m().min() <= 0.0)
    assert crashed


def test_high_risk_keeps_larger_gaps() -> None:
    """The risk schedule works in closed loop: a risk of 1 keeps more distance than 0."""

    def mean_gap(risk_value: float) -> float:
        shield = Shield(ShieldConfig())
        world = PlatoonWorld(
            PlatoonConfig(followers=3, brake_probability=0.0), np.random.default_rng(1), 8.0, 2.5
        )
        gaps = []
        for _ in range(400):
            scene = world.scene()
            risk = np.full(scene.n_vehicles, risk_value)
            out = shield.filter(scene, accel_mps2=world.careless_proposal(), risk=risk)
            accel = out.accel_mps2.copy()
            accel[0] = world.leader_accel()
            world.step(accel, 0.1)
            gaps.append(world.gaps_m().mean())
        return float(np.mean(gaps[-100:]))

    assert mean_gap(1.0) > mean_gap(0.0) + 10.0


def test_proxy_risk_is_in_unit_interval() -> None:
    world = PlatoonWorld(PlatoonConfig(), np.random.default_rng(0), 8.0, 2.5)
    risk = proxy_risk(world.scene())
    assert risk.shape == (6,) and np.all((risk >= 0.0) & (risk <= 1.0))

"""The delay compensator (rarl_safe.shield.delay): a lane of shielded vehicles behind an
adversarial human leader, every reading delayed and perturbed at the sensing bounds; the real
barrier of every relation stays >= 0 with compensation and breaks without it."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.shield.config import SensingBounds
from rarl_safe.shield.delay import DelayCompensator, SensedScene, worst_travel_m
from rarl_safe.verify.adversarial_delay import delayed_lane


@pytest.mark.parametrize("seed", range(8))
def test_real_barrier_stays_non_negative_at_the_bounds(seed: int) -> None:
    out = delayed_lane(ShieldConfig(), seed, 400)
    assert out.crashes == 0 and out.violations == 0
    assert out.min_barrier_m >= -1e-9


def test_without_compensation_the_readings_break_the_barrier() -> None:
    naive = ShieldConfig(sensing=SensingBounds(compensate=False))
    results = [delayed_lane(naive, seed, 400) for seed in range(8)]
    assert min(r.min_barrier_m for r in results) < -1e-3  # the test can fail: bounds matter


def test_beyond_the_bounds_the_guarantee_is_gone() -> None:
    results = [delayed_lane(ShieldConfig(), seed, 400, scale=4.0) for seed in range(8)]
    assert min(r.min_barrier_m for r in results) < 0.0


def test_worst_travel_matches_braking_to_a_stop() -> None:
    assert worst_travel_m(10.0, 1.0, 8.0) == pytest.approx(10.0 - 4.0)
    assert worst_travel_m(4.0, 1.0, 8.0) == pytest.approx(16.0 / 16.0)
    assert worst_travel_m(3.0, 0.0, 8.0) == 0.0


def test_virtual_scene_follows_the_construction() -> None:
    cfg = ShieldConfig()
    comp = DelayCompensator(cfg)
    scene = Scene([20.0, 15.0], [True, False], [[0, 1], [0, -1]], [30.0, 50.0], ("ego", "h"))
    sensed = SensedScene(scene, np.array([0, 0]), np.array([2, 2]), np.array([15.0, 0.0]))
    out = comp.virtual_scene(sensed)
    e_g, e_v, b_l = cfg.sensing.gap_error_m, cfg.sensing.speed_error_mps, cfg.leader_brake
    # No history yet: the ego's travel over the age is bounded by the speed limit.
    travel = 2 * cfg.speed_max_mps * cfg.dt_s
    u_lo = 15.0 - e_v
    assert out.speed_upper_mps[0] == pytest.approx(20.0 + e_v)
    assert out.scene.gap_m[0] == pytest.approx(30.0 - e_g + float(
        worst_travel_m(u_lo, 0.2, b_l)) - travel)
    assert out.scene.speed_mps[2] == pytest.approx(u_lo - b_l * 0.2)
    assert out.scene.gap_m[1] == pytest.approx(50.0 - e_g - travel)
    assert not out.scene.controlled[2]
    assert out.forced.tolist() == [False, False]


def test_negative_virtual_gap_forces_maximum_braking() -> None:
    cfg = ShieldConfig()
    comp = DelayCompensator(cfg)
    scene = Scene([10.0, 0.0], [True, False], [[0, 1]], [0.1], ("ego", "h"))
    sensed = SensedScene(scene, np.array([0, 0]), np.array([0]), np.array([0.0]))
    accel, lc, _ = comp.filter(Shield(cfg), sensed, accel_mps2=[2.0, 0.0], risk=[0.0, 0.0])
    assert accel[0] == pytest.approx(cfg.accel_min_mps2)
    assert lc.tolist() == [0, 0]


def test_sensing_bounds_are_validated() -> None:
    with pytest.raises(ValueError, match="gap_error_m"):
        SensingBounds(gap_error_m=-0.1)
    with pytest.raises(ValueError, match="max_delay_s"):
        SensingBounds(max_delay_s=3.0)
    with pytest.raises(ValueError, match="compensate"):
        SensingBounds(compensate=1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="vehicle_ids"):
        SensedScene(Scene([1.0], [True], [], []), np.array([0]), np.array([], dtype=np.int64),
                    np.array([]))


def test_sensing_bounds_from_plain_data() -> None:
    cfg = ShieldConfig.from_dict({"sensing": {"gap_error_m": 1.0, "compensate": False}})
    assert cfg.sensing == SensingBounds(gap_error_m=1.0, compensate=False)
    assert ShieldConfig().sensing.delay_steps(0.1, human=False) == 1
    assert ShieldConfig().sensing.delay_steps(0.1, human=True) == 3
    with pytest.raises(ValueError, match="unknown key"):
        ShieldConfig.from_dict({"sensing": {"latency_s": 0.1}})

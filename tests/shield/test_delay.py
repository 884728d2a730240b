"""The delay compensator (rarl_safe.shield.delay): a lane of shielded vehicles behind an
adversarial human leader, every reading delayed and perturbed at the sensing bounds; the real
barrier of every relation stays >= 0 with compensation and breaks without it."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import barrier_m, step_exact
from rarl_safe.shield.config import SensingBounds
from rarl_safe.shield.delay import DelayCompensator, SensedScene, worst_travel_m


def _lane(cfg: ShieldConfig, seed: int, steps: int, n_ctrl: int = 3,
          scale: float = 1.0) -> tuple[float, int]:
    """Smallest real barrier over the run and the number of negative real gaps; the sensing
    errors and delays are ``scale`` times the configured bounds (rounded up to steps)."""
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
    worst, crashes = np.inf, 0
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
    return worst, crashes


@pytest.mark.parametrize("seed", range(8))
def test_real_barrier_stays_non_negative_at_the_bounds(seed: int) -> None:
    worst, crashes = _lane(ShieldConfig(), seed, 400)
    assert crashes == 0
    assert worst >= -1e-9


def test_without_compensation_the_readings_break_the_barrier() -> None:
    naive = ShieldConfig(sensing=SensingBounds(compensate=False))
    results = [_lane(naive, seed, 400) for seed in range(8)]
    assert min(w for w, _ in results) < -1e-3  # the test can fail: the bounds matter


def test_beyond_the_bounds_the_guarantee_is_gone() -> None:
    results = [_lane(ShieldConfig(), seed, 400, scale=4.0) for seed in range(8)]
    assert min(w for w, _ in results) < 0.0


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

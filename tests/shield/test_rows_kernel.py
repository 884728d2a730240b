"""The compiled row builder equals the numpy reference bit for bit on random scenes (safe and
unsafe relations, obstacles, human and controlled leaders, standing vehicles)."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import RiskSchedule, Scene, ShieldConfig
from rarl_safe.shield.barrier import actuation_interval, build_rows, joint_relations
from tests.shield.reference_rows import build_rows_numpy

CONFIGS = [ShieldConfig(), ShieldConfig(risk=RiskSchedule(shape=2.0)),
           ShieldConfig(dt_s=0.05, accel_min_mps2=-4.0, leader_brake_mps2=7.0)]


def _scene(rng: np.random.Generator) -> Scene:
    n = int(rng.integers(1, 30))
    speed = np.where(rng.random(n) < 0.15, 0.0, rng.uniform(0.0, 35.0, n))
    ctrl = rng.random(n) < 0.6
    pairs, gaps = [], []
    for i in range(n):
        for _ in range(int(rng.integers(0, 3))):
            j = int(rng.integers(-1, n))
            if j != i:
                pairs.append((i, j))
                gaps.append(float(rng.choice([0.0, rng.uniform(0.0, 5.0), rng.uniform(0, 90)])))
    return Scene(speed, ctrl, np.array(pairs, dtype=np.int64).reshape(-1, 2), np.array(gaps))


@pytest.mark.parametrize("cfg", CONFIGS)
def test_kernel_equals_numpy_reference(cfg: ShieldConfig) -> None:
    rng = np.random.default_rng(16)
    for _ in range(300):
        scene = _scene(rng)
        risk = np.where(scene.controlled, rng.uniform(0.0, 1.0, scene.n_vehicles), np.nan)
        a_lo, a_hi = actuation_interval(scene.speed_mps, cfg)
        joint = joint_relations(scene)
        got = build_rows(scene, risk, a_lo, a_hi, joint, cfg)
        want = build_rows_numpy(scene, risk, a_lo, a_hi, joint, cfg)
        for name in ("pair", "follower", "leader", "kappa", "bound"):
            a, b = getattr(got.rows, name), getattr(want.rows, name)
            assert a.dtype == b.dtype and a.shape == b.shape, name
            assert a.tobytes() == b.tobytes(), name  # bit for bit (zeros' signs included)
        assert got.active_pair.tobytes() == want.active_pair.tobytes()
        assert got.barrier_active_m.tobytes() == want.barrier_active_m.tobytes()

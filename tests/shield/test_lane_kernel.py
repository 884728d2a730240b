"""The compiled lane-change admission equals the numpy reference bit for bit on random scenes
(every refusal reason, claimed gaps, neighbours changing lanes themselves, obstacles)."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import LateralRelations, RiskSchedule, Scene, ShieldConfig
from rarl_safe.shield.barrier import actuation_interval
from rarl_safe.shield.lane_change import LaneChangeReason, admit_lane_changes
from tests.shield.reference_lanes import admit_lane_changes_numpy

CONFIGS = [ShieldConfig(), ShieldConfig(risk=RiskSchedule(shape=2.0), lane_change_duration_s=2.0),
           ShieldConfig(dt_s=0.05, accel_min_mps2=-4.0, leader_brake_mps2=7.0)]


def _scene(rng: np.random.Generator) -> Scene:
    n = int(rng.integers(1, 25))
    speed = np.where(rng.random(n) < 0.1, 0.0, rng.uniform(0.0, 35.0, n))
    ctrl = rng.random(n) < 0.6
    lat, side, role, gap = [], [], [], []
    for i in range(n):
        for _ in range(int(rng.integers(0, 5))):
            j = int(rng.integers(0, n))
            if j != i:
                lat.append((i, j))
                side.append(int(rng.choice([-1, 1])))
                role.append(int(rng.choice([-1, 1])))
                gap.append(float(rng.choice([0.0, rng.uniform(0, 10), rng.uniform(0, 120)])))
    obstacle = np.where(rng.random((n, 2)) < 0.3, rng.uniform(0.0, 150.0, (n, 2)), np.inf)
    lateral = LateralRelations(np.array(lat, dtype=np.int64).reshape(-1, 2), side, role, gap,
                               rng.random((n, 2)) < 0.85, obstacle_m=obstacle,
                               continues=rng.random((n, 2)) < 0.9)
    return Scene(speed, ctrl, np.zeros((0, 2), dtype=np.int64), np.zeros(0), lateral=lateral)


@pytest.mark.parametrize("cfg", CONFIGS)
def test_kernel_equals_numpy_reference(cfg: ShieldConfig) -> None:
    rng = np.random.default_rng(17)
    seen = set()
    for _ in range(400):
        scene = _scene(rng)
        n = scene.n_vehicles
        risk = np.where(scene.controlled, rng.uniform(0.0, 1.0, n), np.nan)
        a_lo, a_hi = actuation_interval(scene.speed_mps, cfg)
        accel = np.where(scene.controlled, rng.uniform(a_lo, a_hi), 0.0)
        proposal = np.where(scene.controlled, rng.integers(-1, 2, n), 0).astype(np.int64)
        got = admit_lane_changes(scene, proposal, accel, risk, cfg)
        want = admit_lane_changes_numpy(scene, proposal, accel, risk, cfg)
        for name in ("admitted", "reason", "barrier_m", "neighbour", "extra_pairs",
                     "extra_gaps_m"):
            a, b = getattr(got, name), getattr(want, name)
            assert a.dtype == b.dtype and a.shape == b.shape, name
            assert a.tobytes() == b.tobytes(), name
        seen.update(want.reason.tolist())
    assert seen >= {int(r) for r in LaneChangeReason}  # every outcome was compared

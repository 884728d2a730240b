"""The compiled comfort bounds equal the numpy reference bit for bit on random scenes (safe and
unsafe comfort relations, standing vehicles, relations that do not count)."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import RiskSchedule, Scene, ShieldConfig
from rarl_safe.shield.barrier import actuation_interval
from rarl_safe.shield.comfort import comfort_bounds
from tests.shield.reference_comfort import comfort_bounds_numpy

CONFIGS = [ShieldConfig(), ShieldConfig(risk=RiskSchedule(shape=2.0)),
           ShieldConfig(dt_s=0.05, accel_min_mps2=-4.0, leader_brake_mps2=7.0)]


@pytest.mark.parametrize("cfg", CONFIGS)
def test_kernel_equals_numpy_reference(cfg: ShieldConfig) -> None:
    rng = np.random.default_rng(19)
    unsafe = bounded = 0
    for _ in range(400):
        n = int(rng.integers(2, 20))
        speed = np.where(rng.random(n) < 0.15, 0.0, rng.uniform(0.0, 35.0, n))
        ctrl = rng.random(n) < 0.5
        pairs, gaps = [], []
        for i in range(n):
            for _ in range(int(rng.integers(0, 3))):
                j = int(rng.integers(-1, n))
                if j != i:
                    pairs.append((i, j))
                    gaps.append(float(rng.choice([0.0, rng.uniform(0, 8), rng.uniform(0, 80)])))
        m = len(pairs)
        scene = Scene(speed, ctrl, np.array(pairs, dtype=np.int64).reshape(-1, 2),
                      np.array(gaps), comfort=rng.random(m) < 0.7)
        risk = np.where(ctrl, rng.uniform(0.0, 1.0, n), np.nan)
        a_lo, a_hi = actuation_interval(scene.speed_mps, cfg)
        got = comfort_bounds(scene, risk, a_lo, a_hi, cfg)
        want = comfort_bounds_numpy(scene, risk, a_lo, a_hi, cfg)
        assert (got is None) == (want is None)
        if got is None or want is None:
            continue
        for name in ("pair", "vehicle", "bound_mps2", "barrier_m"):
            a, b = getattr(got, name), getattr(want, name)
            assert a.dtype == b.dtype and a.shape == b.shape, name
            assert a.tobytes() == b.tobytes(), name
        unsafe += int((want.barrier_m < 0.0).sum())
        bounded += want.pair.size
    assert unsafe > 20 and bounded > 100

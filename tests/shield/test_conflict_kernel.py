"""The compiled pairwise conflict rule equals the numpy reference on random conflicts (every
priority, committed and clearing vehicles, first come first served ties, waits in cycles)."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import ConflictRelations, RiskSchedule, ShieldConfig
from rarl_safe.shield.conflict import yield_obstacles
from tests.shield.reference_conflicts import yield_obstacles as yield_obstacles_numpy

CONFIGS = [ShieldConfig(), ShieldConfig(risk=RiskSchedule(shape=2.0)),
           ShieldConfig(conflict_other_accel_mps2=6.0, dt_s=0.05)]


@pytest.mark.parametrize("cfg", CONFIGS)
def test_kernel_equals_numpy_reference(cfg: ShieldConfig) -> None:
    rng = np.random.default_rng(18)
    stopped = 0
    for _ in range(500):
        n = int(rng.integers(2, 12))
        c = int(rng.integers(0, 14))
        a = rng.integers(0, n, c)
        b = (a + rng.integers(1, n, c)) % n
        entry = np.where(rng.random((c, 2)) < 0.15, rng.uniform(-8.0, 0.0, (c, 2)),
                         rng.uniform(0.0, 60.0, (c, 2)))
        entry[rng.random((c, 2)) < 0.05] = 0.0
        exit_ = entry + rng.uniform(0.0, 20.0, (c, 2))
        rel = ConflictRelations(np.stack([a, b], 1), entry, exit_, rng.integers(-1, 2, c))
        speed = np.where(rng.random(n) < 0.3, 0.0, rng.uniform(0.0, 20.0, n))
        speed[rng.random(n) < 0.1] = 1e-10
        ctrl = rng.random(n) < 0.7
        risk = rng.uniform(0.0, 1.0, n)
        got = yield_obstacles(rel, speed, ctrl, risk, cfg)
        want = yield_obstacles_numpy(rel, speed, ctrl, risk, cfg)
        for x, y in zip(got, want, strict=True):
            assert x.dtype == y.dtype and x.shape == y.shape
            assert x.tobytes() == y.tobytes()
        stopped += int(want[0].sum())
    assert stopped > 100

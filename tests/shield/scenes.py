"""Random scenes for the shield's property tests (seeded numpy generator)."""

from __future__ import annotations

import numpy as np

from rarl_safe.shield import Scene, ShieldConfig
from rarl_safe.shield.barrier import required_gap_m


def random_scene(
    rng: np.random.Generator,
    cfg: ShieldConfig,
    n_max: int = 12,
    unsafe_share: float = 0.15,
) -> tuple[Scene, np.ndarray, np.ndarray]:
    """A scene with random relations, a proposal and a risk vector.

    Gaps are set around each relation's required gap: mostly inside the safe set,
    a share ``unsafe_share`` outside it (cut-ins), so both regimes are exercised.
    """
    n = int(rng.integers(1, n_max + 1))
    speed = rng.uniform(0.0, 35.0, n)
    speed[rng.random(n) < 0.1] = 0.0
    controlled = rng.random(n) < 0.7
    pairs = []
    for i in range(n):
        for _ in range(int(rng.integers(0, 3))):
            if n > 1 and rng.random() < 0.8:
                leader = int(rng.integers(0, n - 1))
                leader += leader >= i
            else:
                leader = -1
            pairs.append((i, leader))
    pair_arr = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    risk = rng.uniform(0.0, 1.0, n)
    risk[rng.random(n) < 0.2] = 0.0
    f, lead_idx = pair_arr[:, 0], pair_arr[:, 1]
    u = np.where(lead_idx >= 0, speed[np.maximum(lead_idx, 0)], 0.0)
    need = required_gap_m(speed[f], u, risk[f], cfg)
    slack = rng.exponential(10.0, f.size)
    cut_in = rng.random(f.size) < unsafe_share
    slack[cut_in] = -rng.uniform(0.0, 1.0, int(cut_in.sum())) * need[cut_in]
    gap = np.maximum(need + slack, 0.0)
    proposal = rng.uniform(cfg.accel_min_mps2 - 2.0, cfg.accel_max_mps2 + 2.0, n)
    return Scene(speed, controlled, pair_arr, gap), proposal, risk

"""Hand-made scenes and synthetic fitted parameters for the risk tests."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rarl_safe.risk import FEATURE_NAMES, RiskParams
from rarl_safe.risk.offline.fit import fit_params


@dataclass
class ToyScene:
    """Satisfies rarl_safe.risk.RiskScene with plain fields, like the SUMO bridge's Scene."""

    ids: list[str]
    speed_mps: np.ndarray
    xy_m: np.ndarray
    pairs: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    gap_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # empty = the default: no acceleration, lane 0, every vehicle controlled
    accel_mps2: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lane_index: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    controlled: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    def __post_init__(self) -> None:
        n = len(self.ids)
        self.speed_mps = np.asarray(self.speed_mps, dtype=float)
        self.xy_m = np.asarray(self.xy_m, dtype=float).reshape(n, 2)
        self.pairs = np.asarray(self.pairs, dtype=np.int64).reshape(-1, 2)
        self.gap_m = np.asarray(self.gap_m, dtype=float).reshape(-1)
        if self.accel_mps2.size == 0:
            self.accel_mps2 = np.zeros(n)
        if self.lane_index.size == 0:
            self.lane_index = np.zeros(n, dtype=np.int64)
        if self.controlled.size == 0:
            self.controlled = np.ones(n, dtype=bool)


def column(name: str) -> int:
    return FEATURE_NAMES.index(name)


def synthetic_training_data(rng: np.random.Generator, n: int = 4000,
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Features whose conflict class shifts inverse TTC, DRAC up and headway, barrier down."""
    labels = (rng.random(n) < 0.2).astype(np.int64)
    shift = np.zeros(len(FEATURE_NAMES))
    shift[[column("inverse_ttc_per_s"), column("drac_mps2")]] = 1.0
    shift[[column("time_headway_s"), column("barrier_m")]] = -1.0
    x = rng.standard_normal((n, len(FEATURE_NAMES))) + labels[:, None] * shift
    return x, labels


def synthetic_params(seed: int = 0) -> RiskParams:
    rng = np.random.default_rng(seed)
    x, y = synthetic_training_data(rng)
    return fit_params(x, y, FEATURE_NAMES, rng, source="synthetic test data")

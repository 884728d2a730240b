"""Configuration of a replay analysis (``rarl-safe replay``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

from rarl_safe._config import check_field_types, config_from_dict
from rarl_safe.risk.config import STATISTICS, RiskConfig
from rarl_safe.risk.recalibration import CALIBRATIONS
from rarl_safe.shield.config import ShieldConfig


@dataclass(frozen=True)
class ReplayConfig:
    """What the replay assumes about the shield, the risk posterior and the counting."""

    seed: int = 0
    """Seed of the risk estimator's generator (its particle filter)."""
    risk_statistic: str = "upper_quantile"
    """Posterior statistic the shield's margins take: "mean" or "upper_quantile" (the
    shield's default)."""
    intervention_tol_mps2: float = 0.01
    """A shielded command below the recorded acceleration by more than this [m/s^2], for a
    barrier reason, counts as an intervention."""
    risk_bins: tuple[float, ...] = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
    """Edges of the risk levels that intervention rates are reported by."""
    plot_vehicles: int = 12
    """Vehicles drawn in the risk-over-time plot (the riskiest ones)."""
    shield: ShieldConfig = field(default_factory=ShieldConfig)
    """The shield the humans are imagined behind; its dt_s is replaced by the recording's step."""
    risk: RiskConfig = field(default_factory=RiskConfig)
    """Risk estimator configuration (the shipped parameters are used)."""
    calibration: str = "real"
    """Risk levels for recorded traffic: "real", the ensemble through the monotone map fitted
    on real recordings (``rarl_safe/risk/data/real_calibration.json``, docs/risk.md), or
    "sim", the SUMO calibration as it is (what the SUMO worlds always use)."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        if self.risk_statistic not in STATISTICS:
            raise ValueError(f"ReplayConfig.risk_statistic must be one of {STATISTICS}, got "
                             f"{self.risk_statistic!r}")
        if not self.intervention_tol_mps2 >= 0.0:
            raise ValueError(f"ReplayConfig.intervention_tol_mps2 must be >= 0, got "
                             f"{self.intervention_tol_mps2!r}")
        bins = self.risk_bins
        if len(bins) < 2 or any(b <= a for a, b in pairwise(bins)) or (
                bins[0] != 0.0 or bins[-1] != 1.0):
            raise ValueError(f"ReplayConfig.risk_bins must increase from 0 to 1, got {bins!r}")
        if self.calibration not in CALIBRATIONS:
            raise ValueError(f"ReplayConfig.calibration must be one of {CALIBRATIONS}, got "
                             f"{self.calibration!r}")
        if self.plot_vehicles < 1:
            raise ValueError(f"ReplayConfig.plot_vehicles must be >= 1, got {self.plot_vehicles}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ReplayConfig:
        """Build from plain data; unknown keys are rejected."""
        return config_from_dict(cls, values)

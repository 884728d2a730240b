"""Configuration of one ``rarl-safe shield`` run."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rarl_safe._config import check_field_types, config_from_dict
from rarl_safe.shield.config import SensingBounds
from rarl_safe.shielded_sumo.sensing import SensingNoise
from scenarios import DEMAND_LEVELS, list_scenarios


@dataclass(frozen=True)
class ShieldRunConfig:
    """One scenario run with the controlled vehicles driven by a controller."""

    scenario: str
    """Scenario id (``rarl-safe scenarios`` lists them), e.g. ``highway-merge-v0``."""
    controller: str
    """Built-in controller name (``sumo``, ``idm``, ``random``, ``careless``) or a Python
    callable ``module:function``."""
    demand: str = "medium"
    """Demand level: ``low``, ``medium`` or ``heavy``."""
    steps: int = 1200
    """Simulation steps to run (0.1 s each), counted from SUMO's start (empty network)."""
    seed: int = 0
    """Seed of the run: demand, SUMO's own seed, the controller's and the particle filter's
    generators all derive from it (the same seed gives the same demand with and without the
    shield)."""
    shielded: bool = True
    """Filter the proposals through the risk posterior and the shield."""
    av_share: float = 0.3
    """Share of the demand's vehicles that are controlled; 0 is the human-only reference (no
    controlled vehicle: the controller and the shield have nothing to do)."""
    conflicts: bool = True
    """Give the shield the junction conflict relations (intersections, roundabouts, merges)."""
    sensing: SensingNoise = field(default_factory=SensingNoise)
    """True delay and error of what the shield and the policy read (docs/shield_delay.md);
    default none. Any delay or error routes the shield through its delay compensator."""
    shield_sensing: SensingBounds | None = None
    """The shield's sensing bounds (``None``: the defaults of ``ShieldConfig``); set it to
    route the shield through the delay compensator even without delay or error."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        if self.scenario not in list_scenarios():
            raise ValueError(f"unknown scenario {self.scenario!r}; choose one of "
                             f"{', '.join(list_scenarios())}")
        if self.demand not in DEMAND_LEVELS:
            raise ValueError(f"unknown demand {self.demand!r}; choose one of "
                             f"{', '.join(DEMAND_LEVELS)}")
        if not (isinstance(self.steps, int) and self.steps >= 1):
            raise ValueError(f"steps must be an int >= 1, got {self.steps!r}")
        if not 0.0 <= self.av_share <= 1.0:
            raise ValueError(f"av_share must be in [0, 1], got {self.av_share!r}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ShieldRunConfig:
        """Build from plain data; unknown keys are rejected."""
        return config_from_dict(cls, values)

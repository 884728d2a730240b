"""SUMO scenario families (highway merge, signalised intersection, roundabout) and the bridge.

Importing this package does not import libsumo (it is imported when a world starts) nor
PettingZoo (imported by :func:`make`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from scenarios.registry import (
    DEMAND_LEVELS,
    ScenarioSpec,
    demand_table,
    get_spec,
    list_scenarios,
    scenario_table,
)

if TYPE_CHECKING:
    from scenarios.env import ScenarioEnv


def make(scenario_id: str, *, demand: str = "medium", av_share: float = 0.3,
         seed: int | None = None, **kwargs: Any) -> ScenarioEnv:
    """The PettingZoo ``ParallelEnv`` of a scenario (see :class:`scenarios.env.ScenarioEnv`
    for the other keyword arguments)."""
    from scenarios.env import ScenarioEnv

    return ScenarioEnv(scenario_id, demand=demand, av_share=av_share, seed=seed, **kwargs)


__all__ = ["DEMAND_LEVELS", "ScenarioSpec", "demand_table", "get_spec", "list_scenarios",
           "make", "scenario_table"]

"""SUMO scenario families (highway merge, signalised intersection, roundabout) and the bridge.

Importing this package does not import libsumo; it is imported when a world is started.
"""

from scenarios.registry import DEMAND_LEVELS, ScenarioSpec, demand_table, get_spec, list_scenarios

__all__ = ["DEMAND_LEVELS", "ScenarioSpec", "demand_table", "get_spec", "list_scenarios"]

"""Recorded driving data: loaders to one trajectory table type, lane maps, and per-step scenes.

Imports nothing from ``rarl_safe``; needs numpy and the standard library only.
"""

from scenarios.replay.commonroad import load_commonroad
from scenarios.replay.detect import FORMATS, detect_format, load_recording, shipped_data
from scenarios.replay.interaction import (
    INTERACTION_COLUMNS,
    load_interaction_csv,
    load_lanelet2_osm,
)
from scenarios.replay.lanemap import ConflictZone, Lanelet, LaneMap
from scenarios.replay.ngsim import NGSIM_COLUMNS, load_ngsim_csv
from scenarios.replay.scene import ReplayScene, replay_scenes
from scenarios.replay.table import ReplayFormatError, Trajectories

__all__ = ["FORMATS", "INTERACTION_COLUMNS", "NGSIM_COLUMNS", "ConflictZone", "LaneMap",
           "Lanelet", "ReplayFormatError", "ReplayScene", "Trajectories", "detect_format",
           "load_commonroad", "load_interaction_csv", "load_lanelet2_osm", "load_ngsim_csv",
           "load_recording", "replay_scenes", "shipped_data"]

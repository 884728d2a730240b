"""Recorded driving data: loaders to one trajectory table type, and per-step scenes.

Imports nothing from ``rarl_safe``; needs numpy and the standard library only.
"""

from scenarios.replay.commonroad import Lanelet, load_commonroad
from scenarios.replay.ngsim import NGSIM_COLUMNS, load_ngsim_csv
from scenarios.replay.scene import ReplayScene, replay_scenes
from scenarios.replay.table import ReplayFormatError, Trajectories

__all__ = ["NGSIM_COLUMNS", "Lanelet", "ReplayFormatError", "ReplayScene", "Trajectories",
           "load_commonroad", "load_ngsim_csv", "replay_scenes"]

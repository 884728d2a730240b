"""Real-data replay (docs/replay.md): recorded trajectories through the risk estimator, the
context recogniser and the shield, with a report."""

from rarl_safe.replay.analysis import Samples, replay, shield_scene
from rarl_safe.replay.config import ReplayConfig
from rarl_safe.replay.run import run_replay

__all__ = ["ReplayConfig", "Samples", "replay", "run_replay", "shield_scene"]

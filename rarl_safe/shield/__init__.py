"""Risk-adaptive CBF-QP safety shield (see docs/shield.md)."""

from rarl_safe.shield.config import RiskSchedule, ShieldConfig
from rarl_safe.shield.conflict import FIRST_COME, ConflictRelations
from rarl_safe.shield.lane_change import LaneChangeReason
from rarl_safe.shield.lateral import LateralRelations
from rarl_safe.shield.result import Reason, ShieldResult
from rarl_safe.shield.scene import OBSTACLE, Scene
from rarl_safe.shield.shield import Shield

__all__ = [
    "FIRST_COME",
    "OBSTACLE",
    "ConflictRelations",
    "LaneChangeReason",
    "LateralRelations",
    "Reason",
    "RiskSchedule",
    "Scene",
    "Shield",
    "ShieldConfig",
    "ShieldResult",
]

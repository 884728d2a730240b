"""The SUMO bridge. Importing it does not import libsumo (done when a world starts)."""

from scenarios.sumo.context import Context, ObstacleKind
from scenarios.sumo.events import CollisionEvent, CollisionLog
from scenarios.sumo.scene import Scene
from scenarios.sumo.world import World, WorldAlreadyRunning

__all__ = ["CollisionEvent", "CollisionLog", "Context", "ObstacleKind", "Scene", "World",
           "WorldAlreadyRunning"]

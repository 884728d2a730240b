"""Feed a :class:`rarl_safe.recording.Recorder` from a SUMO world (``--record``).

Per step: the bridge scene (positions are SUMO's front bumpers; the recorder stores rectangle
centres), the risk posterior, and what the shield did with the proposals; per collision: the
vehicles and which controlled one is at fault (:class:`~.closed_loop.FaultJudge`). Headings
of the humans (the bridge subscribes the angle of controlled vehicles only) and every
vehicle's width come from SUMO directly, the widths once per vehicle.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.recording import Recorder, Recording
from scenarios.sumo.events import CollisionEvent
from scenarios.sumo.scene import Scene as BridgeScene
from scenarios.sumo.world import World


class WorldRecorder:
    """Recorder of one SUMO world; ``meta``: what the run is (scenario, seed, ...)."""

    def __init__(self, world: World, meta: dict[str, Any]) -> None:
        self.world = world
        self.recorder = Recorder({"source": "sumo", "scenario": world.spec.id, **meta},
                                 dt_s=world.dt, net_file=world.spec.net_file)
        self._width: dict[str, float] = {}

    def frame(self, scene: BridgeScene, risk: NDArray[np.float64] | None,
              intervened: NDArray[np.bool_] | None = None,
              fallback: NDArray[np.bool_] | None = None,
              lane_change: NDArray[np.int64] | None = None,
              lane_change_refused: NDArray[np.bool_] | None = None) -> None:
        """The scene about to be stepped, with the flags of the shield's answer to it."""
        veh = self.world.sumo.vehicle
        angle = np.array(scene.heading_deg, dtype=float).reshape(scene.n)
        for i in np.flatnonzero(~np.isfinite(angle)).tolist():
            angle[i] = veh.getAngle(scene.ids[i])
        width = np.array([self._width[v] if v in self._width
                          else self._width.setdefault(v, float(veh.getWidth(v)))
                          for v in scene.ids], dtype=float).reshape(scene.n)
        heading = np.radians(90.0 - angle)  # SUMO: 0 = north, clockwise
        direction = np.stack([np.cos(heading), np.sin(heading)], axis=1)
        centre = np.asarray(scene.xy_m, dtype=float).reshape(scene.n, 2) \
            - 0.5 * scene.length_m[:, None] * direction
        self.recorder.frame(scene.time_s, scene.ids, centre, heading, scene.length_m, width,
                            scene.speed_mps, risk=risk, controlled=scene.controlled,
                            intervened=intervened, fallback=fallback, lane_change=lane_change,
                            lane_change_refused=lane_change_refused)

    def collision(self, event: CollisionEvent, at_fault: str | None) -> None:
        self.recorder.collision(event.collider, event.victim, at_fault)

    def recording(self) -> Recording:
        return self.recorder.recording()

"""Built-in controllers written in Python: IDM + MOBIL, random, careless.

* ``idm``: :func:`scenarios.sumo.reference.idm_accel` against every relation of the scene
  (vehicle leaders and the bridge's virtual obstacles: red lights, crossings, yield points,
  lane ends) with the lane's speed limit as desired speed, and
  :func:`scenarios.sumo.reference.mobil_lane_change` (MOBIL, seeded spread of the changes).
  A sensible driver: the shield should rarely need to act. Where MOBIL keeps the lane, the
  route decides (``strategic``, default on): SUMO's lane-change model is asked for its
  strategic wish (``vehicle.getLaneChangeState``: the lane the route needs, e.g. the outer
  ring lane before a roundabout exit), taken when SUMO does not report it blocked. Without
  it an AV on a lane that does not lead to its exit stands at the lane's end and, on a full
  ring, locks it (docs/liveness.md).
* ``random``: a uniform acceleration over the actuation interval every step and, with
  probability ``lane_change_rate``, a lane change to a random side.
* ``careless``: the closed loop's proposal
  (:func:`rarl_safe.shielded_sumo.closed_loop.aggressive_proposal`):
  full throttle with probability 0.7, else uniform; random lane changes. Ignores everything.
"""

from __future__ import annotations

import numpy as np

from rarl_safe.controllers.base import Proposal
from rarl_safe.shield import ShieldConfig
from rarl_safe.shielded_sumo.closed_loop import aggressive_proposal
from scenarios.sumo.lanes import DEFAULT_SPEED_MPS, scene_lanes
from scenarios.sumo.reference import idm_accel, mobil_lane_change
from scenarios.sumo.scene import Scene as BridgeScene
from scenarios.sumo.world import World

FloatArray = np.ndarray


def lane_speed_limits(scene: BridgeScene, world: World | None) -> FloatArray:
    """(N,) speed limit of each vehicle's lane [m/s]."""
    got = scene_lanes(scene)
    if got is not None:
        return np.asarray(got[0].speed[got[1]], dtype=float)
    table = world.net.lane_speed_mps if world is not None else {}
    return np.array([table.get(ln, DEFAULT_SPEED_MPS) for ln in scene.lane_ids], dtype=float)


class IdmMobilController:
    """IDM car following and MOBIL lane changes (scenarios.sumo.reference)."""

    name = "idm"

    def __init__(self, speed_factor: float = 1.0, strategic: bool = True) -> None:
        self.speed_factor = speed_factor
        self.strategic = strategic
        self._world: World | None = None
        self._rng = np.random.default_rng(0)

    def reset(self, world: World, rng: np.random.Generator) -> None:
        self._world, self._rng = world, rng

    def __call__(self, scene: BridgeScene) -> Proposal:
        v0 = self.speed_factor * lane_speed_limits(scene, self._world)
        accel = np.where(scene.controlled, idm_accel(scene, v0), 0.0)
        lc = mobil_lane_change(scene, v0, self._rng).astype(np.int64)
        if self.strategic and self._world is not None:
            lc = strategic_lane_change(self._world, scene, lc)
        return accel, lc


STRATEGIC_GAP_M = 2.0  # least gap to a neighbour on the target lane, plus the time gaps
STRATEGIC_LEAD_S = 0.5  # time gap to the new leader (at the ego's speed)
STRATEGIC_FOLLOW_S = 1.0  # time gap of the new follower (at its speed)
STRATEGIC_BRAKE_MPS2 = 4.0  # the new follower's braking to match the ego's speed


def strategic_lane_change(world: World, scene: BridgeScene, lc: np.ndarray) -> np.ndarray:
    """``lc`` with SUMO's strategic wish (LC2013, from the route) where it is 0: per controlled
    vehicle on a normal lane, the side SUMO's model wants for strategic reasons and does not
    report blocked, if the target lane's gaps are safe by the module's time-gap rule (the
    change is executed at once, unchecked by SUMO, and its state is a step old)."""
    from rarl_safe.controllers.sumo_model import LCA_BLOCKED, LCA_LEFT, LCA_RIGHT, LCA_STRATEGIC

    veh = world.sumo.vehicle
    out = lc.copy()
    unsafe = _unsafe_sides(scene)
    for i in scene.controlled_idx.tolist():
        if out[i] != 0 or scene.lane_ids[i].startswith(":"):
            continue
        for side, bit in ((-1, LCA_RIGHT), (1, LCA_LEFT)):
            if (i, side) in unsafe:
                continue
            state = int(veh.getLaneChangeState(scene.ids[i], side)[0])
            if state & bit and state & LCA_STRATEGIC and not state & LCA_BLOCKED:
                out[i] = side
                break
    return out


def _unsafe_sides(scene: BridgeScene) -> set[tuple[int, int]]:
    """(vehicle, side) whose target lane has a neighbour alongside or too close: the new
    leader within ``STRATEGIC_GAP_M + STRATEGIC_LEAD_S * v``, the new follower within
    ``STRATEGIC_GAP_M + STRATEGIC_FOLLOW_S * v_f + (v_f - v)+**2 / (2 STRATEGIC_BRAKE_MPS2)``."""
    v = scene.speed_mps
    over = scene.lat_overlap if scene.lat_overlap.size else np.zeros(len(scene.lat_gap_m), bool)
    out: set[tuple[int, int]] = set()
    for (i, j), side, role, gap, o in zip(scene.lat_pairs.tolist(), scene.lat_side.tolist(),
                                          scene.lat_role.tolist(), scene.lat_gap_m.tolist(),
                                          over.tolist(), strict=True):
        if role > 0:
            need = STRATEGIC_GAP_M + STRATEGIC_LEAD_S * float(v[i])
        else:
            closing = max(float(v[j]) - float(v[i]), 0.0)
            need = (STRATEGIC_GAP_M + STRATEGIC_FOLLOW_S * float(v[j])
                    + closing * closing / (2.0 * STRATEGIC_BRAKE_MPS2))
        if o or gap < need:
            out.add((i, int(side)))
    return out


class RandomController:
    """Uniform accelerations, occasional random lane changes."""

    name = "random"

    def __init__(self, config: ShieldConfig, lane_change_rate: float = 0.02) -> None:
        self.low, self.high = config.accel_min_mps2, config.accel_max_mps2
        self.lane_change_rate = lane_change_rate
        self._rng = np.random.default_rng(0)

    def reset(self, world: World, rng: np.random.Generator) -> None:
        self._rng = rng

    def __call__(self, scene: BridgeScene) -> Proposal:
        n, rng = scene.n, self._rng
        accel = rng.uniform(self.low, self.high, n)
        side = rng.choice(np.array([-1, 1]), n)
        lc = np.where(rng.random(n) < self.lane_change_rate, side, 0)
        ctrl = scene.controlled
        return np.where(ctrl, accel, 0.0), np.where(ctrl, lc, 0).astype(np.int64)


class CarelessController:
    """Mostly full throttle and random lane changes: the closed loop's stress proposal."""

    name = "careless"

    def __init__(self, config: ShieldConfig, lane_change_rate: float = 0.05) -> None:
        self.config = config
        self.lane_change_rate = lane_change_rate
        self._rng = np.random.default_rng(0)

    def reset(self, world: World, rng: np.random.Generator) -> None:
        self._rng = rng

    def __call__(self, scene: BridgeScene) -> Proposal:
        return aggressive_proposal(self._rng, scene, self.config,
                                   lane_change_rate=self.lane_change_rate)

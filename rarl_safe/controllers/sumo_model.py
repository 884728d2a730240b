"""``sumo``: SUMO's own car-following (Krauss) and lane-change (LC2013) logic, made aggressive.

The bridge takes SUMO's own control away from the controlled vehicles (speed mode 32, lane-
change mode 256, docs/scenarios.md), so SUMO's models are *asked* rather than obeyed. Exact
semantics, per controlled vehicle and step:

* Parameters. At ``reset`` the controlled vType (``av``) gets ``tau`` = ``tau_s`` (0.5 s;
  the most aggressive human of the scenarios has 0.7 s), ``accel`` = ``accel_mps2``,
  ``decel`` = ``decel_mps2`` and no driver imperfection (``sigma`` 0); each controlled vehicle,
  when first seen, gets speed factor ``speed_factor`` and the LC2013 parameters ``lc_params``
  (assertive, speed-greedy, little cooperation). The speed factor defaults to 1.0: the shield
  caps speed at the network's top limit, so a speeding model would mostly measure that cap
  rather than the safety rules. The type id
  stays ``av`` (per-vehicle car-following setters would give the vehicle a private type
  ``av@<id>`` and hide it from the collision classification).
* Acceleration. SUMO's next speed is ``min(v + accel*dt, vehicle.getAllowedSpeed)`` (the
  lane limit times the speed factor), lowered to ``vehicle.getFollowSpeed(id, v, g, u,
  b_leader, leader)`` for every vehicle leader of the scene (``g`` = bumper gap minus the
  ego's minGap, as SUMO's own leader gaps are; ``b_leader`` = the leader's ``decel``: Krauss
  assumes a leader brakes at most that hard) and to ``vehicle.getStopSpeed(id, v, g)`` for
  every virtual obstacle of the scene (red light, occupied crossing, junction yield point,
  lane end; ``g`` = distance minus minGap). The proposal is ``(v_next - v) / dt``: exactly
  the acceleration SUMO's model would drive with from this state (ballistic update).
* Lane change. ``vehicle.getLaneChangeState(id, d)[0]`` for left (``d = +1``) and right
  (``-1``): the LC2013 model's own state from the last lane-change evaluation (it runs for
  controlled vehicles although it may not act). A side is proposed when the model wants it
  (the direction bit with a reason: strategic, cooperative, speed gain, keep right) and does
  not report it blocked (``LCA_BLOCKED``); a strategic wish wins over the others.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rarl_safe.controllers.base import Proposal
from scenarios.drivers import AV_TYPE_PREFIX
from scenarios.sumo.scene import Scene as BridgeScene
from scenarios.sumo.world import World

# traci.constants lane-change state bits (kept here: importing traci is not needed)
LCA_LEFT, LCA_RIGHT, LCA_STRATEGIC = 2, 4, 8
LCA_CHANGE_REASONS = 33016  # strategic | cooperative | speed gain | keep right | TraCI | sublane
LCA_BLOCKED = 268459520

DEFAULT_LC_PARAMS: dict[str, float] = {
    "lcAssertive": 2.0,
    "lcSpeedGain": 2.5,
    "lcCooperative": 0.3,
    "lcKeepRight": 0.5,
}


class SumoModelController:
    """Proposals from SUMO's Krauss and LC2013 models with aggressive parameters."""

    name = "sumo"

    def __init__(self, tau_s: float = 0.5, accel_mps2: float = 3.0, decel_mps2: float = 6.0,
                 speed_factor: float = 1.0, lc_params: dict[str, float] | None = None) -> None:
        if tau_s <= 0.0 or accel_mps2 <= 0.0 or decel_mps2 <= 0.0 or speed_factor <= 0.0:
            raise ValueError("tau_s, accel_mps2, decel_mps2 and speed_factor must be positive")
        self.tau_s, self.accel_mps2, self.decel_mps2 = tau_s, accel_mps2, decel_mps2
        self.speed_factor = speed_factor
        self.lc_params = dict(DEFAULT_LC_PARAMS if lc_params is None else lc_params)
        self._world: World | None = None
        self._configured: set[str] = set()
        self._decel: dict[str, float] = {}

    def reset(self, world: World, rng: np.random.Generator) -> None:
        self._world = world
        self._configured, self._decel = set(), {}
        vt = world.sumo.vehicletype
        vt.setTau(AV_TYPE_PREFIX, self.tau_s)
        vt.setAccel(AV_TYPE_PREFIX, self.accel_mps2)
        vt.setDecel(AV_TYPE_PREFIX, self.decel_mps2)
        vt.setImperfection(AV_TYPE_PREFIX, 0.0)

    def _configure(self, veh: Any, vid: str) -> None:
        veh.setSpeedFactor(vid, self.speed_factor)
        for key, value in self.lc_params.items():
            veh.setParameter(vid, f"laneChangeModel.{key}", f"{value}")
        self._configured.add(vid)

    def _leader_decel(self, veh: Any, vid: str) -> float:
        got = self._decel.get(vid)
        if got is None:
            got = self._decel[vid] = float(veh.getDecel(vid))
        return got

    def __call__(self, scene: BridgeScene) -> Proposal:
        if self._world is None:
            raise RuntimeError("SumoModelController.reset(world, rng) was not called")
        world = self._world
        veh = world.sumo.vehicle
        dt = world.dt
        n = scene.n
        accel = np.zeros(n)
        lc = np.zeros(n, dtype=np.int64)
        ctrl = scene.controlled_idx.tolist()
        if not ctrl:
            return accel, lc
        ids, v = scene.ids, scene.speed_mps
        rows: dict[int, list[tuple[int, float]]] = {}
        for (f, ld), g in zip(scene.pairs.tolist(), scene.gap_m.tolist(), strict=True):
            if scene.controlled[f]:
                rows.setdefault(f, []).append((ld, g))
        for i in ctrl:
            vid = ids[i]
            if vid not in self._configured:
                self._configure(veh, vid)
            vi = float(v[i])
            min_gap = float(veh.getMinGap(vid))
            v_next = min(vi + self.accel_mps2 * dt, float(veh.getAllowedSpeed(vid)))
            for ld, g in rows.get(i, ()):
                net = max(g - min_gap, 0.0)
                if ld >= 0:
                    lead = ids[ld]
                    v_next = min(v_next, float(veh.getFollowSpeed(
                        vid, vi, net, float(v[ld]), self._leader_decel(veh, lead), lead)))
                else:
                    v_next = min(v_next, float(veh.getStopSpeed(vid, vi, net)))
            accel[i] = (max(v_next, 0.0) - vi) / dt
            lc[i] = self._lane_choice(veh, vid)
        return accel, lc

    @staticmethod
    def _lane_choice(veh: Any, vid: str) -> int:
        best, strategic = 0, False
        for side, bit in ((1, LCA_LEFT), (-1, LCA_RIGHT)):
            state = int(veh.getLaneChangeState(vid, side)[0])
            wants = bool(state & bit) and bool(state & LCA_CHANGE_REASONS)
            if not wants or state & LCA_BLOCKED:
                continue
            is_strategic = bool(state & LCA_STRATEGIC)
            if best == 0 or (is_strategic and not strategic):
                best, strategic = side, is_strategic
        return best

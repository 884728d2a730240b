"""Yield decisions of controlled vehicles on links without priority: worst-case gap test, then
commitment.

A gap test re-run every step can tell an approaching vehicle "go" and later, once it is past
the point where it can still stop, "yield": the obstacle then appears closer than its stopping
distance and the vehicle enters anyway (roundabout-v0, heavy, careless controller, seed 0,
t = 86.3 s: a ring car that had slowed to 5.5 m/s sped up again; the entry's yield obstacle
appeared 14.5 m ahead of an AV at 13.4 m/s, which needs 14.9 m to stop). For an ego whose link
has no priority (``junction_rows``'s ``prio`` False) two rules make a "go" final:

* *worst-case foe*: the gap test assumes the foe accelerates at ``FOE_ACCEL_MPS2`` (the
  quickest vType: humans' highest ``accel``) up to ``FOE_SPEED_FACTOR`` times the speed limit
  of its lane or its junction path (humans' highest ``speedFactor`` plus two ``speedDev``),
  not that it keeps its speed, so a foe that speeds up within what its vType can do does not
  turn a passed test into a failed one. A foe stopped (below ``STOPPED_MPS``) at a link
  without priority itself (a red light, a yield) keeps the constant-speed test: it has to
  give way (``junction_rows``);
* *commitment*, per (ego, foe, ego path, foe path): the ego's obstacle for the pair lies
  ``gap`` ahead (``CONFLICT_MARGIN_M`` before the point). While ``gap >= v * COMMIT_REACTION_S
  + v**2 / (2 EGO_BRAKE_MPS2)`` (it can still stop, with a reaction margin) the decision is
  re-made every step. The first step it is past that point with the gap test passing, the
  pair is committed: no yield for it any more, whatever the test says later. (A "go" of the
  other rules with the test failing, e.g. past a human stopped short of the point, is not
  committed: it is re-made every step.) A yield already shown lasts while the test fails
  (the ego obeying it stays able to stop), also once the ego's front is past the stop line
  on its way to an obstacle inside the junction while the foe is still outside (the rule for
  an ego inside and a foe outside says go). A new yield that the ego could not obey at all
  (``gap < v**2 / (2 EGO_BRAKE_MPS2)``: a foe just seen, a light just turned yellow, a waiting
  human that starts) is reported (``conflict_ego_yields``: the shield's conflict rule gives
  the foe priority and decides with its own zone and commitment) but gets no obstacle row.
  A foe *covering* the point (front less than ``AT_POINT_M`` before it, rear not past it) is
  a yield with its row for any pair, committed or not: that is occupancy, not a gap.

So a yield obstacle row never appears closer than ``v**2 / (2 EGO_BRAKE_MPS2)`` to a vehicle
that obeyed the earlier ones, an occupied point aside (the reaction margin covers the step
between two decisions: ``COMMIT_REACTION_S`` exceeds ``dt + a dt / EGO_BRAKE_MPS2`` for the
step and accelerations of the scenarios). Commitments are dropped when the pair is no longer
a conflict (ego past the point, foe clear of it: a pair missing on one step starts afresh) or
a vehicle leaves.
"""

from __future__ import annotations

import numpy as np

from scenarios.drivers import AV_PARAMS, HUMAN_RANGES, TRUCK_PARAMS
from scenarios.sumo.netinfo import NetInfo

EGO_BRAKE_MPS2 = float(AV_PARAMS["decel"])  # controlled vehicles' braking (vType ``av``)
FOE_ACCEL_MPS2 = max(HUMAN_RANGES["accel"][1], float(AV_PARAMS["accel"]),
                     float(TRUCK_PARAMS["accel"]))
FOE_SPEED_FACTOR = HUMAN_RANGES["speedFactor"][1] + 2 * 0.1  # + 2 speedDev (drivers.py)
COMMIT_REACTION_S = 0.5
MIN_SPEED_CAP_MPS = 0.1

PairKey = tuple[str, str, int, int]


def capped_arrival_s(dist_m: np.ndarray, speed_mps: np.ndarray, accel_mps2: float,
                     cap_mps: np.ndarray) -> np.ndarray:
    """Time to cover ``dist_m`` from ``speed_mps`` accelerating at ``accel_mps2`` > 0 up to
    ``cap_mps`` (at least the current speed), then at that speed."""
    d = np.maximum(dist_m, 0.0)
    v = np.maximum(speed_mps, 0.0)
    cap = np.maximum(np.maximum(cap_mps, v), MIN_SPEED_CAP_MPS)
    d_acc = (cap * cap - v * v) / (2.0 * accel_mps2)
    t_acc = (-v + np.sqrt(v * v + 2.0 * accel_mps2 * d)) / accel_mps2
    t_cap = (cap - v) / accel_mps2 + (d - d_acc) / cap
    return np.where(d <= d_acc, t_acc, t_cap)


def stop_distance_m(speed_mps: np.ndarray, reaction_s: float = 0.0) -> np.ndarray:
    """Distance a controlled vehicle needs to stop: ``v * reaction_s + v**2 / (2 B)``."""
    v = np.maximum(speed_mps, 0.0)
    return v * reaction_s + v * v / (2.0 * EGO_BRAKE_MPS2)


class YieldGate:
    """The commitments of controlled vehicles at links without priority (module docstring),
    kept across steps; one per world (held by :class:`scenarios.sumo.junctions.NextLinks`)."""

    def __init__(self, net: NetInfo) -> None:
        self.net = net
        self.path_speed = np.array([net.lane_speed_mps.get(p, 0.0) for p in net.path_ids])
        self.state: dict[PairKey, bool] = {}  # True: committed (go); False: yield shown
        self._step = self._decided = 0  # the state holds the pairs decided on step _decided

    def new_step(self) -> None:
        self._step += 1

    def forget(self, vid: str) -> None:
        if self.state:
            self.state = {k: s for k, s in self.state.items() if vid not in (k[0], k[1])}

    def foe_arrival_s(self, lanes: list[str], fj: np.ndarray, foe_code: np.ndarray,
                      df: np.ndarray, foe_speed: np.ndarray) -> np.ndarray:
        """Earliest time the foes ``fj`` (on ``lanes[fj]``, taking paths ``foe_code``) can
        bring their fronts over ``df`` to the point (worst-case foe)."""
        lane_speed = self.net.lane_speed_mps
        limit = np.array([lane_speed.get(lanes[j], 0.0) for j in fj.tolist()], dtype=float)
        limit = np.maximum(limit.reshape(-1), self.path_speed[foe_code])
        return capped_arrival_s(df, foe_speed, FOE_ACCEL_MPS2, FOE_SPEED_FACTOR * limit)

    def decide(self, ids: list[str], ei: np.ndarray, fj: np.ndarray, ego_code: np.ndarray,
               foe_code: np.ndarray, minor: np.ndarray, y: np.ndarray, late: np.ndarray,
               cover: np.ndarray, gap_m: np.ndarray, ego_speed: np.ndarray,
               ego_in: np.ndarray, foe_in: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Final yield decisions of the pairs ``(ei, fj)`` and which of them get an obstacle
        row: ``y`` (the rules' decisions, made with the worst-case foe) with the commitments
        applied to the ``minor`` pairs (ego's link without priority); ``late`` where the gap
        test fails, ``cover`` where the foe covers the point, ``gap_m`` the ego's distance to
        the pair's obstacle, ``ego_speed`` per pair, ``ego_in`` / ``foe_in`` where each is
        inside the junction. Updates the state (only the pairs seen now are kept)."""
        if self._decided != self._step - 1:  # a step without conflicts: nothing carries over
            self.state = {}
        self._decided = self._step
        idx = np.flatnonzero(minor)
        keys: list[PairKey] = [(ids[int(ei[k])], ids[int(fj[k])], int(ego_code[k]),
                                int(foe_code[k])) for k in idx.tolist()]
        prev = [self.state.get(key) for key in keys]
        was = np.array([p is True for p in prev], dtype=bool)
        shown = np.array([p is False for p in prev], dtype=bool)
        v, gap, yi, li = ego_speed[idx], gap_m[idx], y[idx], late[idx]
        firm = gap < stop_distance_m(v, COMMIT_REACTION_S)  # past its commit point
        cannot = gap < stop_distance_m(v)  # could not stop before a new obstacle
        occupied = yi & cover[idx]
        # a yield shown lasts while the test fails, also once the ego's front is past the
        # stop line on its way to an obstacle inside the junction (the inside rule says go)
        wants = (yi | (shown & li & ego_in[idx] & ~foe_in[idx])) & ~occupied & ~was
        keep = wants & (shown | ~cannot)
        out_i = occupied | wants  # reported (the shield's conflict priority)
        row_i = occupied | keep  # a new yield the ego cannot obey gets no obstacle row
        commit = was | (~out_i & firm & ~li)  # only a passed gap test commits
        self.state = {key: bool(c) for key, c, o in zip(keys, commit.tolist(), row_i.tolist(),
                                                       strict=True) if c or o}
        out, show = y.copy(), y.copy()
        out[idx], show[idx] = out_i, row_i
        return out, show

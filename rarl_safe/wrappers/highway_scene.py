"""A shield :class:`~rarl_safe.shield.Scene` around one highway-env vehicle (docs/wrappers.md).

highway-env positions are vehicle centres on lanes (``StraightLane``, ``SineLane``,
``CircularLane``) of a road graph; everything here is built from its public objects
(``road.vehicles``, ``road.objects``, ``road.network``, ``lane.local_coordinates``,
``lane.on_lane``). For the ego, index 0 of the scene:

* **path**: its lane (and, during a lane change, its target lane) and the lanes that follow
  along its route (``network.next_lane``) up to ``horizon_m``, as a centre line sampled every
  ``SAMPLE_M``; every vehicle whose centre is within ``ON_PATH_M`` of it ahead is a leader
  row with the bumper gap along the path (shortened by ``SAMPLE_M``), every static object
  (merge-v0's obstacle) a stationary obstacle row (leader -1);
* **conflicts**: a vehicle not on the path whose own path (its lane and the next ones, up to
  ``horizon_m``) comes within ``CONFLICT_DIST_M`` of the ego's path gives a conflict relation
  at that point (zone +- ``ZONE_HALF_M``) with the priority the other vehicle's: highway-env's
  humans do not reliably yield, so the ego goes only when it can clear the zone first
  (vehicles on the ego's path lanes, ahead or behind, are car-following, not conflicts);
* **lateral**: the leader and follower on each adjacent lane of the same road
  (``road.neighbour_vehicles``); a change is allowed where that lane exists. Lane ids grow to
  the right in highway-env, so the lane ``id - 1`` is on the left (+1).

Speeds below 0 (highway-env lets vehicles reverse) are taken as 0 in the scene.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield import ConflictRelations, LateralRelations, Scene

FloatArray = NDArray[np.float64]
CONFLICT_DIST_M = 2.5  # lane centre lines closer than this cross or merge
ZONE_HALF_M = 3.0  # half length of a conflict zone along each path
SAMPLE_M = 0.5  # resolution of the sampled lane centre lines (gaps are shortened by it)
ON_PATH_M = 1.8  # a centre this close to the path's centre line is on the path (lanes: 4 m)
MAX_PATH_LANES = 8


@dataclass
class LocalScene:
    """The scene, the highway-env vehicles behind its indices, and arrays for the risk."""

    scene: Scene
    vehicles: list[Any]
    lane_index: NDArray[np.int64]
    xy_m: FloatArray
    accel_mps2: FloatArray


def _length(v: Any) -> float:
    return float(getattr(v, "LENGTH", 5.0))


class SceneBuilder:
    """Builds local scenes on one road network (lane paths and their samples are cached)."""

    def __init__(self, horizon_m: float = 120.0) -> None:
        self.horizon_m = horizon_m
        self._samples: dict[Any, tuple[FloatArray, FloatArray]] = {}
        self._paths: dict[tuple[Any, ...], tuple[FloatArray, FloatArray]] = {}

    def _sampled(self, network: Any, lane_index: Any) -> tuple[FloatArray, FloatArray]:
        got = self._samples.get(lane_index)
        if got is None:
            lane = network.get_lane(lane_index)
            s = np.arange(0.0, float(lane.length) + SAMPLE_M, SAMPLE_M)
            xy = np.array([lane.position(si, 0.0) for si in s], dtype=float).reshape(-1, 2)
            got = self._samples[lane_index] = (s, xy)
        return got

    def _lane_path(self, network: Any, lane_index: Any, route: tuple[Any, ...],
                   ) -> tuple[FloatArray, FloatArray]:
        """Centre line from the start of ``lane_index`` along the route (or the road's
        closest continuation): (along [m] from that start, xy), cached."""
        key = (lane_index, route)
        got = self._paths.get(key)
        if got is not None:
            return got
        along, pts = [], []
        offset, idx, todo, seen = 0.0, lane_index, list(route), {lane_index}
        reach = self.horizon_m + float(network.get_lane(lane_index).length)
        while True:
            s, xy = self._sampled(network, idx)
            along.append(offset + s)
            pts.append(xy)
            offset += float(network.get_lane(idx).length)
            if offset >= reach or len(seen) >= MAX_PATH_LANES:
                break
            end = network.get_lane(idx).position(network.get_lane(idx).length, 0.0)
            nxt = network.next_lane(idx, route=todo, position=end)
            if nxt in seen:
                break
            seen.add(nxt)
            idx = nxt
        got = self._paths[key] = (np.concatenate(along), np.concatenate(pts).reshape(-1, 2))
        return got

    def path(self, network: Any, vehicle: Any, lane_index: Any) -> tuple[FloatArray, FloatArray]:
        """The vehicle's path ahead: (along [m] from its centre, xy) up to ``horizon_m``."""
        route = list(getattr(vehicle, "route", None) or [])
        roads = [r[:2] for r in route]
        # the route from the road being driven on (next_lane warns about any other start)
        route = route[roads.index(lane_index[:2]):] if lane_index[:2] in roads else []
        along, xy = self._lane_path(network, lane_index, tuple(route))
        s0 = float(network.get_lane(lane_index).local_coordinates(vehicle.position)[0])
        keep = (along >= s0 - 1.0) & (along <= s0 + self.horizon_m)
        return along[keep] - s0, xy[keep]

    def build(self, road: Any, ego: Any) -> LocalScene:
        """The local scene of ``ego`` (index 0, the only controlled vehicle of the scene)."""
        network = road.network
        near = [v for v in road.vehicles
                if v is not ego and np.linalg.norm(v.position - ego.position) < self.horizon_m]
        objects = [o for o in getattr(road, "objects", [])
                   if getattr(o, "solid", True) and type(o).__name__ != "Landmark"
                   and np.linalg.norm(o.position - ego.position) < self.horizon_m]
        vehicles = [ego, *near]
        half_e = 0.5 * _length(ego)
        pairs: list[tuple[int, int]] = []
        gaps: list[float] = []
        lanes = [ego.lane_index]
        target = getattr(ego, "target_lane_index", None)
        if target is not None and target != ego.lane_index:
            lanes.append(target)
        on_path: set[int] = set()
        others = [*near, *objects]
        ego_path = self.path(network, ego, ego.lane_index)
        if others:
            centres = np.array([o.position for o in others], dtype=float).reshape(-1, 2)
            for lane_idx in lanes:
                along, xy = ego_path if lane_idx == ego.lane_index else self.path(
                    network, ego, lane_idx)
                if along.size == 0:
                    continue
                dist = np.linalg.norm(centres[:, None, :] - xy[None, :, :], axis=2)
                nearest = np.argmin(dist, axis=1)
                hit = dist[np.arange(len(others)), nearest] < ON_PATH_M
                for k in np.flatnonzero(hit).tolist():
                    centre = float(along[nearest[k]])
                    if centre <= 0.0:
                        continue
                    other = others[k]
                    gap = centre - half_e - 0.5 * _length(other) - SAMPLE_M
                    j = k + 1 if k < len(near) else -1
                    pairs.append((0, j))
                    gaps.append(max(gap, 0.0))
                    if j >= 0:
                        on_path.add(j)
        path_lanes = set(lanes)
        skip = on_path | {k for k, v in enumerate(vehicles) if k and v.lane_index in path_lanes}
        conflicts = self._conflicts(network, ego_path, vehicles, skip)
        index = {id(v): k for k, v in enumerate(vehicles)}
        lateral = self._lateral(road, ego, index)
        speed = np.array([max(float(v.speed), 0.0) for v in vehicles])
        ctrl = np.zeros(len(vehicles), dtype=bool)
        ctrl[0] = True
        scene = Scene(speed_mps=speed, controlled=ctrl,
                      pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2),
                      gap_m=np.array(gaps, dtype=float), lateral=lateral, conflicts=conflicts,
                      vehicle_ids=[f"veh{id(v)}" for v in vehicles])
        lane_ids = np.array([int(v.lane_index[2]) if v.lane_index else 0 for v in vehicles],
                            dtype=np.int64)
        xy_all = np.array([v.position for v in vehicles], dtype=float).reshape(-1, 2)
        accel = np.array([float((getattr(v, "action", None) or {}).get("acceleration", 0.0))
                          for v in vehicles])
        return LocalScene(scene, vehicles, np.maximum(lane_ids, 0), xy_all, accel)

    def _conflicts(self, network: Any, ego_path: tuple[FloatArray, FloatArray],
                   vehicles: list[Any], skip: set[int]) -> ConflictRelations:
        ego = vehicles[0]
        e_along, e_xy = ego_path
        rows, entry, exit_, prio = [], [], [], []
        for k, other in enumerate(vehicles[1:], start=1):
            if k in skip or not other.lane_index or e_xy.size == 0:
                continue
            o_along, o_xy = self.path(network, other, other.lane_index)
            if o_xy.size == 0:
                continue
            dist = np.linalg.norm(e_xy[:, None, :] - o_xy[None, :, :], axis=2)
            close = dist < CONFLICT_DIST_M
            if not close.any():
                continue
            # the first point of the ego's path that the other path reaches
            i_e = int(np.flatnonzero(close.any(axis=1))[0])
            i_o = int(np.argmin(dist[i_e]))
            d = np.array([e_along[i_e], o_along[i_o]])
            half = 0.5 * np.array([_length(ego), _length(other)])
            rows.append((0, k))
            entry.append(d - ZONE_HALF_M - half)
            exit_.append(d + ZONE_HALF_M + half)
            prio.append(1)
        return ConflictRelations(np.array(rows, dtype=np.int64).reshape(-1, 2),
                                 np.array(entry).reshape(-1, 2), np.array(exit_).reshape(-1, 2),
                                 np.array(prio, dtype=np.int64))

    @staticmethod
    def _lateral(road: Any, ego: Any, index: dict[int, int]) -> LateralRelations:
        network = road.network
        allowed = np.zeros((len(index), 2), dtype=bool)
        rows, sides, roles, gaps = [], [], [], []
        lane_idx = ego.lane_index
        if lane_idx:
            n_lanes = len(network.graph[lane_idx[0]][lane_idx[1]])
            s_e = float(network.get_lane(lane_idx).local_coordinates(ego.position)[0])
            for side, k in ((1, lane_idx[2] - 1), (-1, lane_idx[2] + 1)):
                if not 0 <= k < n_lanes:
                    continue
                allowed[0, 1 if side == 1 else 0] = True
                side_idx = (lane_idx[0], lane_idx[1], k)
                lane = network.get_lane(side_idx)
                for role, other in zip((1, -1), road.neighbour_vehicles(ego, side_idx),
                                       strict=True):
                    j = index.get(id(other)) if other is not None else None
                    if j is None:
                        continue
                    s_o = float(lane.local_coordinates(other.position)[0])
                    gap = abs(s_o - s_e) - 0.5 * (_length(ego) + _length(other))
                    rows.append((0, j))
                    sides.append(side)
                    roles.append(role)
                    gaps.append(max(gap, 0.0))
        return LateralRelations(np.array(rows, dtype=np.int64).reshape(-1, 2),
                                np.array(sides, dtype=np.int64), np.array(roles, dtype=np.int64),
                                np.array(gaps, dtype=float), allowed)

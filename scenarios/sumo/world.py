"""A SUMO world: start, command controlled vehicles, step, read the scene, close.

* One world per process with libsumo (a singleton inside SUMO): starting a second one while the
  first is open raises :class:`WorldAlreadyRunning`. ``backend="traci"`` runs SUMO (or
  ``sumo-gui`` with ``gui=True``) in another process with the same API.
* SUMO runs with ``--step-method.ballistic true`` (constant acceleration within a step, as the
  shield integrates), ``--step-length 0.1`` by default, ``--collision.check-junctions true`` and
  ``--collision.action warn`` (or ``remove``; never ``none``, which reports nothing).
* Controlled vehicles (vType ``av``) get speed mode 32 (all of SUMO's checks off: safe speed,
  max accel/decel, right of way, red lights) and lane-change mode 256 (no lane change of its
  own; our requests are executed unless the target place is taken when SUMO makes the change,
  bits 8-9 = 1, "avoid immediate collisions": a human two lanes over can take the same gap in
  the same step, after the shield checked it; heavy highway merge, ``idm`` shielded, seed
  31337, t = 415.0 s, ``hw_in.389`` and ``ramp.76`` changed into ``hw_acc_1`` side by side).
  A commanded acceleration ``a`` is applied
  as ``vehicle.setSpeed(id, max(0, v + a*dt))``: with the ballistic update and all checks off
  the vehicle ends the step at exactly that speed and moves ``(v + v')/2 * dt``, i.e. constant
  acceleration ``a`` over the step (accelerations below ``-v/dt`` stop it at the end of the
  step). ``setAcceleration`` and ``slowDown`` were not used: both spread a change over a
  duration and go through SUMO's speed filtering, so the applied acceleration is less exact.
  A set speed persists: an uncommanded controlled vehicle keeps its speed (a = 0).
* Command bounds (the checks SUMO no longer makes): a commanded acceleration is clipped to the
  vehicle's vType interval ``[-decel, accel]`` (read at departure) and, before that, capped at
  ``(limit - v) / dt`` with ``limit`` the speed limit of the vehicle's lane, so a controlled
  vehicle never accelerates past the limit (with or without the shield; a vehicle entering a
  slower lane above its limit brakes towards it at most at ``decel``). ``last_clipped`` counts
  the vehicles whose command was changed on the last ``apply``.
* ``--seed`` is drawn from the world's ``np.random.Generator``, as is the demand.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from operator import itemgetter
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from scenarios.demand import DemandConfig, DemandSample, sample_demand, write_routes
from scenarios.drivers import is_av_type
from scenarios.registry import ScenarioSpec, get_spec
from scenarios.sumo.context import label_contexts
from scenarios.sumo.deadlock import DeadlockDetector
from scenarios.sumo.events import CollisionLog, loops_xml
from scenarios.sumo.junctions import NextLinks, junction_rows
from scenarios.sumo.lanes import DEFAULT_SPEED_MPS, LaneTable, scene_lanes
from scenarios.sumo.netinfo import NetInfo, load_netinfo
from scenarios.sumo.scene import (
    VAR_ACCELERATION,
    VAR_ANGLE,
    VAR_LANE_ID,
    VAR_LANEPOSITION,
    VAR_LEADER,
    VAR_POSITION,
    VAR_ROUTE_INDEX,
    VAR_SPEED,
    ObstacleRows,
    Scene,
    lane_end_rows,
    lateral_rows,
    leader_rows,
    tls_rows,
)
from scenarios.sumo.targets import TargetLanes

SPEED_MODE_ALL_CHECKS_OFF = 32
LANE_CHANGE_MODE_NO_AUTONOMY = 256  # no own changes; requests avoid immediate collisions
# subscribed for every vehicle (road id and lane index follow from the lane id: LaneTable)
SUB_VARS = (VAR_SPEED, VAR_LANE_ID, VAR_LANEPOSITION, VAR_POSITION, VAR_ACCELERATION)
SUB_VARS_CONTROLLED = (*SUB_VARS, VAR_ROUTE_INDEX, VAR_ANGLE)
_ACTIVE: dict[str, Any] = {}  # backend "libsumo" -> the open World
_PICK = itemgetter(VAR_SPEED, VAR_LANEPOSITION, VAR_ACCELERATION, VAR_POSITION, VAR_LANE_ID,
                   VAR_LEADER)


class WorldAlreadyRunning(RuntimeError):
    """A libsumo world is already open in this process (libsumo is a singleton)."""


class World:
    def __init__(
        self, scenario: str | ScenarioSpec, rng: np.random.Generator, *,
        demand: str = "medium", av_share: float = 0.3, truck_share: float = 0.1,
        duration_s: float = 3600.0, step_length: float = 0.1, backend: str = "libsumo",
        gui: bool = False, collision_action: str = "warn", leader_lookahead_m: float = 150.0,
        junction_lookahead_m: float = 60.0, yield_horizon_s: float = 1.5,
        extra_args: tuple[str, ...] = (), check_junctions: bool = True,
    ) -> None:
        if collision_action not in ("warn", "remove"):
            raise ValueError("collision_action must be 'warn' or 'remove' ('none' reports nothing)")
        if backend not in ("libsumo", "traci"):
            raise ValueError("backend must be 'libsumo' or 'traci'")
        self.spec = get_spec(scenario) if isinstance(scenario, str) else scenario
        self.rng = rng
        self.cfg = DemandConfig(demand, av_share, truck_share, duration_s)
        self.dt = step_length
        self.backend, self.gui, self.collision_action = backend, gui, collision_action
        self.leader_lookahead_m = leader_lookahead_m
        self.junction_lookahead_m = junction_lookahead_m
        self.yield_horizon_s = yield_horizon_s
        self.extra_args = extra_args
        self.check_junctions = check_junctions  # off only to measure what SUMO then misses
        self.collisions = CollisionLog()
        self.deadlock = DeadlockDetector(dt_s=step_length)  # scenarios/sumo/deadlock.py
        self.demand_sample: DemandSample | None = None
        self.net: NetInfo = load_netinfo(self.spec.net_file)
        self.lanes = LaneTable(self.net)
        self._links: NextLinks | None = None
        self._targets: TargetLanes | None = None
        self._static: tuple[list[str], dict[str, int], np.ndarray, np.ndarray, np.ndarray,
                            np.ndarray] = ([], {}, np.zeros(0), np.zeros(0),
                                           np.zeros(0, dtype=bool), np.zeros((0, 2)))
        self._sumo: Any = None
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self._loops: list[tuple[str, str, float]] = []
        self._len: dict[str, float] = {}
        self._min_gap: dict[str, float] = {}
        self._ctrl: dict[str, bool] = {}
        self._lane_idx: dict[str, tuple[str, int]] = {}
        self._last_lc: dict[str, float] = {}
        self._last_edge: dict[str, str] = {}
        self._entered: dict[str, tuple[float, bool]] = {}
        self._routes: dict[str, tuple[str, ...]] = {}
        self._accel_bounds: dict[str, tuple[float, float]] = {}  # vid -> (-decel, accel)
        self.last_clipped = 0
        self.scene: Scene | None = None
        self.time_s = 0.0

    # ------------------------------------------------------------------ lifecycle
    def _binary(self) -> str:
        name = "sumo-gui" if self.gui else "sumo"
        if self.backend == "libsumo":
            return name  # ignored by libsumo
        found = shutil.which(name) or str(Path(sys.executable).parent / name)
        if not Path(found).exists():
            raise FileNotFoundError(f"{name} not found: install eclipse-sumo for backend='traci'")
        return found

    def _command(self, route_file: Path, add_file: Path, seed: int) -> list[str]:
        return [
            self._binary(), "-n", str(self.spec.net_file), "-r", str(route_file),
            "-a", str(add_file),
            "--step-length", f"{self.dt}", "--step-method.ballistic", "true",
            "--seed", str(seed), "--collision.check-junctions",
            "true" if self.check_junctions else "false",
            "--collision.action", self.collision_action, "--time-to-teleport", "-1",
            "--no-step-log", "true", "--no-warnings", "true", "--duration-log.disable", "true",
            "--begin", "0", "--end", f"{self.cfg.duration_s + 600.0}", *self.extra_args,
        ]

    def start(self) -> Scene:
        """Draw the demand, write the route and detector files, start SUMO; return the scene."""
        if self._sumo is not None:
            raise RuntimeError("world already started; close() it first")
        if self.backend == "libsumo" and "libsumo" in _ACTIVE:
            raise WorldAlreadyRunning(
                "a libsumo world is already running in this process (libsumo is a singleton): "
                "close() it first, or use backend='traci' / another process")
        self.demand_sample = sample_demand(self.spec, self.cfg, self.rng)
        seed = int(self.rng.integers(0, 2**31 - 1))
        self._tmp = tempfile.TemporaryDirectory(prefix="rarl_scn_")
        tmp = Path(self._tmp.name)
        route = write_routes(self.spec, self.demand_sample, tmp / "demand.rou.xml")
        lanes = [k for k in self.net.lane_length if k.rsplit("_", 1)[0] in
                 self.spec.measurement_edges]
        self._loops = [(f"loop_{ln}", ln, self.spec.loop_pos_m) for ln in sorted(lanes)]
        add = tmp / "loops.add.xml"
        add.write_text(loops_xml(self._loops))
        cmd = self._command(route, add, seed)
        if self.backend == "libsumo":
            import libsumo

            libsumo.start(cmd)
            self._sumo = libsumo
            _ACTIVE["libsumo"] = self
        else:
            import traci

            label = f"world{id(self)}"
            traci.start(cmd, label=label)
            self._sumo = traci.getConnection(label)
        self.time_s = 0.0
        self._links = NextLinks(self._sumo, self.net)
        self._targets = TargetLanes(self._sumo, self.net, self._links)
        self._static = ([], {}, np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool),
                        np.zeros((0, 2)))
        for d in (self._ctrl, self._len, self._min_gap, self._lane_idx, self._last_lc,
                  self._last_edge, self._entered, self._routes, self._accel_bounds):
            d.clear()
        self.collisions = CollisionLog()
        self.deadlock = DeadlockDetector(dt_s=self.dt)
        return self._collect()

    def close(self) -> None:
        """Release SUMO (idempotent)."""
        try:
            if self._sumo is not None:
                self._sumo.close()
        finally:
            self._sumo = None
            if _ACTIVE.get("libsumo") is self:
                del _ACTIVE["libsumo"]
            if self._tmp is not None:
                self._tmp.cleanup()
                self._tmp = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def sumo(self) -> ModuleType | Any:
        if self._sumo is None:
            raise RuntimeError("world not started")
        return self._sumo

    # ------------------------------------------------------------------ stepping
    def apply(self, accel: np.ndarray | None = None, lane_change: np.ndarray | None = None) -> None:
        """Command the controlled vehicles of the current scene.

        ``accel`` (N,) m/s² and ``lane_change`` (N,) in {-1, 0, +1} (right, keep, left) are
        aligned with ``self.scene``; entries of uncontrolled vehicles are ignored, NaN keeps the
        previous command; vehicles removed since the scene was read are skipped.
        """
        sc = self.scene
        if sc is None:
            raise RuntimeError("world not started")
        veh = self.sumo.vehicle
        ctrl = sc.controlled_idx
        if ctrl.size and any(sc.ids[i] not in self._len for i in ctrl.tolist()):
            ctrl = np.array([i for i in ctrl.tolist() if sc.ids[i] in self._len],
                            dtype=ctrl.dtype)  # some were removed since the scene was read
        if accel is not None and ctrl.size:
            a = self.bounded_accel(sc, ctrl, np.asarray(accel, dtype=float)[ctrl])
            ok = np.isfinite(a)
            v = np.maximum(0.0, sc.speed_mps[ctrl] + a * self.dt)
            for i, vi in zip(ctrl[ok].tolist(), v[ok].tolist(), strict=True):
                veh.setSpeed(sc.ids[i], vi)
        if lane_change is not None and ctrl.size:
            lc = np.asarray(lane_change)[ctrl]
            for i, d in zip(ctrl.tolist(), lc.tolist(), strict=True):
                if int(d) != 0:
                    veh.changeLaneRelative(sc.ids[i], int(np.sign(d)), self.dt)

    def bounded_accel(self, sc: Scene, ctrl: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The commands ``a`` of the controlled rows ``ctrl`` within the lane's speed limit
        and the vType's interval (module docstring); NaN stays NaN."""
        v = sc.speed_mps[ctrl]
        got = scene_lanes(sc)
        if got is not None:
            limit = np.asarray(got[0].speed[got[1][ctrl]], dtype=float)
        else:
            limit = np.array([self.net.lane_speed_mps.get(sc.lane_ids[i], DEFAULT_SPEED_MPS)
                              for i in ctrl.tolist()], dtype=float)
        bounds = self._bounds_of(sc)[ctrl]
        out = np.minimum(a, (limit - v) / self.dt)
        out = np.minimum(np.maximum(out, bounds[:, 0]), bounds[:, 1])
        out = np.where(np.isfinite(a), out, np.nan)
        self.last_clipped = int(np.sum(np.isfinite(a) & (np.abs(out - a) > 1e-9)))
        return out

    def _bounds_of(self, sc: Scene) -> np.ndarray:
        """(N, 2) vType acceleration interval of the scene's vehicles (-inf, inf for those
        without one), built once per scene."""
        got: np.ndarray | None = sc.__dict__.get("_accel_bounds")
        if got is None:
            get, free = self._accel_bounds.get, (-np.inf, np.inf)
            got = np.array([get(v, free) for v in sc.ids], dtype=float).reshape(sc.n, 2)
            sc.__dict__["_accel_bounds"] = got
        return got

    def loop_counts(self) -> dict[str, int]:
        """Vehicles past each measurement edge's loops since the start (summed over its
        lanes); the difference of two readings gives the flow of a window."""
        out: dict[str, int] = dict.fromkeys(self.spec.measurement_edges, 0)
        for lid, lane, _ in self._loops:
            out[lane.rsplit("_", 1)[0]] += int(
                self.sumo.inductionloop.getIntervalVehicleNumber(lid))
        return out

    def step(self, accel: np.ndarray | None = None,
             lane_change: np.ndarray | None = None) -> Scene:
        """Apply commands, advance one step, record collisions; return the new scene."""
        self.apply(accel, lane_change)
        self.sumo.simulationStep()
        self.time_s = float(self.sumo.simulation.getTime())
        self.collisions.record(self.time_s, self.sumo.simulation.getCollisions(), is_av_type)
        scene = self._collect()
        self.deadlock.observe(scene, self)
        return scene

    def remove(self, vid: str) -> None:
        """Take vehicle ``vid`` out of SUMO between steps (a collided one under ``warn``).

        Its subscriptions are dropped first: libsumo keeps those of a vehicle removed between
        steps and the next ``simulationStep`` fails with "Vehicle ... is not known". Such a
        vehicle is not reported as arrived either, so its bookkeeping is dropped here. A
        vehicle the world no longer tracks (already removed, or arrived) is ignored.
        """
        veh = self.sumo.vehicle
        if vid not in self._len:
            return
        veh.unsubscribe(vid)
        veh.remove(vid)
        self._forget(vid)

    def _forget(self, vid: str) -> None:
        for d in (self._ctrl, self._len, self._min_gap, self._lane_idx, self._last_lc,
                  self._last_edge, self._entered, self._routes, self._accel_bounds):
            d.pop(vid, None)
        if self._links is not None:
            self._links.forget(vid)
        if self._targets is not None:
            self._targets.forget(vid)

    @property
    def done(self) -> bool:
        return self.sumo.simulation.getMinExpectedNumber() <= 0

    def throughput_vph(self) -> dict[str, float]:
        """Vehicles per hour past each measurement edge's loops since the start."""
        hours = max(self.time_s, self.dt) / 3600.0
        out: dict[str, float] = dict.fromkeys(self.spec.measurement_edges, 0.0)
        for lid, lane, _ in self._loops:
            out[lane.rsplit("_", 1)[0]] += self.sumo.inductionloop.getIntervalVehicleNumber(lid)
        return {k: v / hours for k, v in out.items()}

    # ------------------------------------------------------------------ scene
    def _on_depart(self, vid: str) -> None:
        veh = self.sumo.vehicle
        ctrl = is_av_type(veh.getTypeID(vid))
        self._ctrl[vid] = ctrl
        self._len[vid] = float(veh.getLength(vid))
        self._min_gap[vid] = float(veh.getMinGap(vid))
        veh.subscribe(vid, SUB_VARS_CONTROLLED if ctrl else SUB_VARS)
        veh.subscribeLeader(vid, self.leader_lookahead_m)
        if ctrl:
            self._routes[vid] = tuple(veh.getRoute(vid))
            self._accel_bounds[vid] = (-float(veh.getDecel(vid)), float(veh.getAccel(vid)))
            veh.setSpeedMode(vid, SPEED_MODE_ALL_CHECKS_OFF)
            veh.setLaneChangeMode(vid, LANE_CHANGE_MODE_NO_AUTONOMY)

    def _static_arrays(self, ids: list[str]) -> tuple[dict[str, int], np.ndarray, np.ndarray,
                                                      np.ndarray, np.ndarray]:
        """Index, length, minGap, controlled and (N, 2) vType acceleration interval (-inf, inf
        for humans) of the vehicles, rebuilt when ``ids`` change."""
        st = self._static
        if st[0] != ids:
            n = len(ids)
            free = (-np.inf, np.inf)
            st = (ids, {v: i for i, v in enumerate(ids)},
                  np.array([self._len[v] for v in ids], dtype=float).reshape(n),
                  np.array([self._min_gap[v] for v in ids], dtype=float).reshape(n),
                  np.array([self._ctrl.get(v, False) for v in ids], dtype=bool).reshape(n),
                  np.array([self._accel_bounds.get(v, free) for v in ids],
                           dtype=float).reshape(n, 2))
            self._static = st
        return st[1], st[2], st[3], st[4], st[5]

    def _collect(self) -> Scene:
        sim = self.sumo.simulation
        links = self._links
        assert links is not None
        links.new_step()
        for vid in sim.getDepartedIDList():
            self._on_depart(vid)
        for vid in sim.getArrivedIDList():
            self._forget(vid)
        subs: dict[str, dict[int, Any]] = self.sumo.vehicle.getAllSubscriptionResults()
        # (libsumo can hand back results of a previous, closed run: keep this run's vehicles)
        ids = [v for v, s in subs.items() if v in self._len and VAR_LEADER in s]
        n = len(ids)
        index, length, min_gap, controlled, bounds = self._static_arrays(ids)
        vals = [subs[v] for v in ids]
        # one pass over the results (a C-level item getter per vehicle), then one contiguous
        # array per column: the observer, the risk posterior and the shield read them as they are
        if n:
            cols = tuple(zip(*map(_PICK, vals), strict=True))
            speed, pos, acc = (np.array(c, dtype=float) for c in cols[:3])
            xy = np.array(cols[3], dtype=float).reshape(n, 2)
            lanes, leads = list(cols[4]), cols[5]
        else:
            speed, pos, acc, xy = np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((0, 2))
            lanes, leads = [], ()
        tab = self.lanes
        lc = tab.codes(lanes)
        lane_index, lane_len = tab.index[lc], tab.length[lc]
        rows = ObstacleRows()
        leader_rows(leads, min_gap, index, rows)
        ctrl = np.flatnonzero(controlled).tolist()
        heading = np.full(n, np.nan)
        route_index: dict[int, int] = {}
        for i in ctrl:
            heading[i] = vals[i][VAR_ANGLE]
            route_index[i] = int(vals[i][VAR_ROUTE_INDEX])
        if self.net.tls_ids:
            tls_rows(self.sumo, ctrl, ids, rows, self.junction_lookahead_m)
        lane_end_rows(ctrl, ids, lanes, pos, lane_len, route_index, self._routes,
                      self.net.lane_next_edges, rows, self.leader_lookahead_m)
        conf = junction_rows(self.net, links, ids, lanes, tab.path[lc], tab.approach[lc],
                             lane_len, pos, controlled, speed, length, rows,
                             self.junction_lookahead_m, self.yield_horizon_s, self._entered,
                             self.time_s, rows.arrays()[0])
        lat = lateral_rows(self.sumo, ctrl, ids, self._min_gap, index, lane_index,
                           tab.n_lanes[lc])
        assert self._targets is not None
        target = self._targets.collect(ctrl, ids, lanes, tab.road, lc, lane_index,
                                       tab.n_lanes[lc], pos, self.leader_lookahead_m,
                                       self.junction_lookahead_m)
        pairs, gaps, kinds = rows.arrays()
        since_lc, merge, entry = self._lane_history(ctrl, ids, lanes, lc, pos)
        scene = Scene(
            time_s=self.time_s, ids=ids, speed_mps=speed, accel_mps2=acc,
            lane_ids=lanes, lane_index=lane_index, lane_pos_m=pos,
            length_m=length.copy(), xy_m=xy, controlled=controlled.copy(), pairs=pairs,
            gap_m=gaps, pair_kind=kinds,
            lat_pairs=lat[0], lat_side=lat[1], lat_role=lat[2], lat_gap_m=lat[3],
            conflicts=conf[0], conflict_ego_dist_m=conf[1], conflict_foe_dist_m=conf[2],
            conflict_ego_yields=conf[3], overlap=rows.overlap(), lat_overlap=lat[4],
            heading_deg=heading, lat_continues=target[0], lat_obstacle_m=target[1],
            lat_obstacle_kind=target[2], since_lane_change_s=since_lc,
        )
        scene.__dict__["_index"] = dict(index)
        scene.__dict__["_lane_codes"] = lc
        scene.__dict__["_lane_table"] = tab
        scene.__dict__["_accel_bounds"] = bounds
        scene.context = label_contexts(n, speed, pairs, gaps, kinds, merge, entry, since_lc,
                                       controlled)
        self.scene = scene
        return scene

    def _lane_history(self, ctrl: list[int], ids: list[str], lanes: list[str],
                      lane_codes: np.ndarray, pos: np.ndarray,
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Seconds since the last lane change, on-merge-lane and roundabout-entry masks
        (controlled vehicles only; the others stay inf / False)."""
        n = len(ids)
        since = np.full(n, np.inf)
        merge = np.zeros(n, dtype=bool)
        entry = np.zeros(n, dtype=bool)
        spec, t, tab = self.spec, self.time_s, self.lanes
        codes = lane_codes.tolist()
        index, lane_len = tab.index.tolist(), tab.length.tolist()
        for i in ctrl:
            vid = ids[i]
            k = codes[i]
            road, lane_i = tab.road[k], index[k]
            prev = self._lane_idx.get(vid)
            if prev is not None and prev[0] == road and prev[1] != lane_i:
                self._last_lc[vid] = t
            self._lane_idx[vid] = (road, lane_i)
            if vid in self._last_lc:
                since[i] = t - self._last_lc[vid]
            if road[0] != ":":
                self._last_edge[vid] = road
            merge[i] = lanes[i] in spec.merge_lanes
            if spec.entry_edges and self._last_edge.get(vid) in spec.entry_edges:
                rest = lane_len[k] - float(pos[i])
                entry[i] = road[0] == ":" or rest < 50.0
        return since, merge, entry

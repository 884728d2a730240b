"""Deadlock detector: a network that stands still, and who waits for whom.

SUMO runs with teleport off (``--time-to-teleport -1``), so a deadlock is permanent and a
throughput figure measured across one measures its onset, not traffic. The detector watches
the mean speed of every vehicle in the network, each step:

* a *standstill* begins when that mean falls below ``STOP_MPS`` (0.1 m/s) and ends when it
  rises again (or the network empties); one that lasts ``WINDOW_S`` (60 s) is a *deadlock*;
  ``deadlock_s`` sums the length of every deadlock, each from its standstill's start;
* a vehicle is *stuck* once it has stood (below ``STOP_MPS``) for ``WINDOW_S`` without a
  break; ``vehicles_stuck_60s`` is the largest number stuck at once over the run;
* when a deadlock is declared, the *wait-for graph* of the standing vehicles is dumped
  (:meth:`DeadlockDetector.graph`): an edge ``waiter -> waits_for`` with its reason, and the
  cycles of that graph (a cycle of waits that nothing outside it can break).

Reasons (``REASONS``): ``leader`` (a vehicle ahead on its lane, or on a diverging path of the
same junction, within ``QUEUE_GAP_M``), ``conflict-zone yield`` (the bridge told the
controlled vehicle to yield to that foe: :mod:`scenarios.sumo.junctions`), ``yield gate`` (the
same on a link without priority, held by :mod:`scenarios.sumo.yield_gate`), ``blocked exit``
(keep clear: the controlled vehicle's exit lane has no room; edges to the slow vehicles on
it), ``sumo right-of-way`` (a human that SUMO's junction model makes wait for a foe:
``vehicle.getJunctionFoes`` with the ego's response bit set, foes within
``JUNCTION_FOE_DIST_M`` of the conflict: a superset of the one it waits for), ``refused lane
change`` (hints given by the caller, e.g. the shield run: the shield refused a lane change
towards those neighbours). A standing vehicle with no edge (a red light, an empty road
ahead) is reported with its nearest virtual obstacle's kind.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.scene import Scene

STOP_MPS = 0.1
WINDOW_S = 60.0
QUEUE_GAP_M = 10.0  # a standing vehicle waits for a leader closer than this
JUNCTION_FOE_DIST_M = 30.0  # a standing human's junction foes: its look-ahead and theirs
MAX_DUMPS = 5  # graphs kept per run (one per deadlock; the first ones)
REASONS: tuple[str, ...] = ("leader", "conflict-zone yield", "yield gate", "blocked exit",
                            "sumo right-of-way", "refused lane change")


@dataclass
class DeadlockDetector:
    """Per-step standstill bookkeeping of one run (module docstring); one per world start."""

    dt_s: float = 0.1
    stop_mps: float = STOP_MPS
    window_s: float = WINDOW_S
    deadlock_s: float = 0.0
    """Simulated seconds spent in deadlocks (standstills of ``window_s`` or longer)."""
    vehicles_stuck_60s: int = 0
    """Most vehicles at once that had stood for ``window_s`` or longer."""
    dumps: list[dict[str, Any]] = field(default_factory=list)
    """The wait-for graphs of the first ``MAX_DUMPS`` deadlocks (:meth:`graph`)."""
    low_since: float | None = None
    standing_since: dict[str, float] = field(default_factory=dict)
    hints: list[tuple[str, str, str]] = field(default_factory=list)
    _in_deadlock: bool = False

    @property
    def in_deadlock(self) -> bool:
        """The network has stood still for ``window_s`` and still does."""
        return self._in_deadlock

    def hint(self, waiter: str, waits_for: str, reason: str) -> None:
        """An edge only the caller knows (e.g. a lane change the shield refused), used if the
        next observed step dumps the graph; hints are dropped after every step."""
        self.hints.append((waiter, waits_for, reason))

    def observe(self, scene: Scene, world: Any = None) -> dict[str, Any] | None:
        """Account one step; return the wait-for graph when a deadlock is declared now."""
        t, speed = scene.time_s, scene.speed_mps
        stand = speed < self.stop_mps
        prev = self.standing_since
        self.standing_since = {v: prev.get(v, t) for v in
                               (scene.ids[i] for i in np.flatnonzero(stand).tolist())}
        stuck = sum(t - t0 >= self.window_s - 1e-9 for t0 in self.standing_since.values())
        self.vehicles_stuck_60s = max(self.vehicles_stuck_60s, stuck)
        hints, self.hints = self.hints, []
        out = None
        if scene.n and float(speed.mean()) < self.stop_mps:
            if self.low_since is None:
                self.low_since = t
            if self._in_deadlock:
                self.deadlock_s += self.dt_s
            elif t - self.low_since >= self.window_s - 1e-9:
                self._in_deadlock = True
                self.deadlock_s += t - self.low_since
                if len(self.dumps) < MAX_DUMPS:
                    out = self.graph(scene, world, hints)
                    self.dumps.append(out)
        else:
            self.low_since, self._in_deadlock = None, False
        return out

    def metrics(self) -> dict[str, Any]:
        """``deadlock_s``, ``vehicles_stuck_60s`` and the graphs (``deadlocks``)."""
        return {"deadlock_s": round(self.deadlock_s, 3),
                "vehicles_stuck_60s": self.vehicles_stuck_60s, "deadlocks": list(self.dumps)}

    def graph(self, scene: Scene, world: Any = None,
              hints: list[tuple[str, str, str]] | None = None) -> dict[str, Any]:
        """The wait-for graph of the standing vehicles of ``scene`` and its cycles.

        ``world`` (a started :class:`scenarios.sumo.world.World`, optional) adds what only
        SUMO and the bridge's memory know: the yield gate's state, exit lanes, humans'
        junction foes. ``where`` gives the lane and position of every vehicle on a cycle."""
        edges = wait_edges(scene, world, self.stop_mps, hints or [])
        ids = scene.ids
        stand = {ids[i] for i in np.flatnonzero(scene.speed_mps < self.stop_mps).tolist()}
        edges = [e for e in edges if e[0] in stand]
        waiting = {e[0] for e in edges}
        kinds = _nearest_kind(scene)
        idle = {v: kinds.get(v, "none") for v in sorted(stand - waiting)}
        cycles = find_cycles(edges)
        on_cycle: dict[str, int] = {}
        for cyc in cycles:
            for _, _, reason in cyc:
                on_cycle[reason] = on_cycle.get(reason, 0) + 1
        index = scene.index()
        where = {v: f"{scene.lane_ids[index[v]]}@{float(scene.lane_pos_m[index[v]]):.1f}"
                    f"{' (controlled)' if scene.controlled[index[v]] else ''}"
                 for cyc in cycles for v, _, _ in cyc}
        return {
            "time_s": scene.time_s, "since_s": self.low_since, "where": where, "vehicles": scene.n,
            "standing": len(stand), "controlled_standing": int(np.count_nonzero(
                scene.controlled & (scene.speed_mps < self.stop_mps))),
            "edges": [list(e) for e in edges],
            "cycles": [[list(e) for e in cyc] for cyc in cycles],
            "cycle_reasons": on_cycle,
            "standing_without_edge": idle,
        }


def wait_edges(scene: Scene, world: Any, stop_mps: float,
               hints: list[tuple[str, str, str]]) -> list[tuple[str, str, str]]:
    """Every (waiter, waits_for, reason) edge the scene (and ``world``) shows."""
    ids = scene.ids
    out: set[tuple[str, str, str]] = set()
    kind = scene.pair_kind
    for (f, ld), g, k in zip(scene.pairs.tolist(), scene.gap_m.tolist(), kind.tolist(),
                             strict=True):
        if ld >= 0 and k == ObstacleKind.VEHICLE and g < QUEUE_GAP_M:
            out.add((ids[f], ids[ld], "leader"))
    gate = _gate_state(world)
    for (e, f), y in zip(scene.conflicts.tolist(), scene.conflict_ego_yields.tolist(),
                         strict=True):
        if y:
            gated = any(k[0] == ids[e] and k[1] == ids[f] and s is False for k, s in gate)
            out.add((ids[e], ids[f], "yield gate" if gated else "conflict-zone yield"))
    if world is not None:
        out |= _exit_edges(scene, world)
        out |= _sumo_foe_edges(scene, world, stop_mps)
    known = set(ids)
    out |= {h for h in hints if h[0] in known and h[1] in known}
    return sorted(out)


def _gate_state(world: Any) -> list[tuple[tuple[str, str, int, int], bool]]:
    links = getattr(world, "_links", None)
    return list(links.gate.state.items()) if links is not None else []


def _exit_edges(scene: Scene, world: Any) -> set[tuple[str, str, str]]:
    """Controlled vehicles held by a blocked exit -> the slow vehicles on that exit lane."""
    links = getattr(world, "_links", None)
    if links is None or scene.pairs.size == 0:
        return set()
    ids, lanes = scene.ids, scene.lane_ids
    held = np.unique(scene.pairs[scene.pair_kind == ObstacleKind.EXIT_BLOCKED, 0]).tolist()
    out: set[tuple[str, str, str]] = set()
    for i in held:
        got = links._cache.get(ids[i])
        exit_lane = world.net.path_to.get(got[3], "") if got is not None else ""
        for j, lane in enumerate(lanes):
            if lane == exit_lane and scene.speed_mps[j] < 2.0:
                out.add((ids[i], ids[j], "blocked exit"))
    return out


def _sumo_foe_edges(scene: Scene, world: Any, stop_mps: float) -> set[tuple[str, str, str]]:
    """Standing humans -> the junction foes SUMO makes them give way to."""
    veh = world.sumo.vehicle
    ids = scene.ids
    known = set(ids)
    out: set[tuple[str, str, str]] = set()
    for i in np.flatnonzero(~scene.controlled & (scene.speed_mps < stop_mps)).tolist():
        try:
            foes = veh.getJunctionFoes(ids[i], JUNCTION_FOE_DIST_M)
        except Exception:  # a vehicle SUMO no longer knows has no foes
            continue
        for foe in foes:  # (id, egoDist, foeDist, egoExit, foeExit, lanes, egoResponse, ...)
            foe_id, foe_dist, ego_response = foe[0], float(foe[2]), bool(foe[7])
            if ego_response and foe_id in known and foe_dist <= JUNCTION_FOE_DIST_M:
                out.add((ids[i], foe_id, "sumo right-of-way"))
    return out


def _nearest_kind(scene: Scene) -> dict[str, str]:
    """Vehicle id -> the kind of its nearest virtual obstacle (red light, crossing, ...)."""
    best: dict[int, tuple[float, int]] = {}
    for (f, ld), g, k in zip(scene.pairs.tolist(), scene.gap_m.tolist(),
                             scene.pair_kind.tolist(), strict=True):
        if ld < 0 and (f not in best or g < best[f][0]):
            best[f] = (g, k)
    return {scene.ids[f]: ObstacleKind(k).name.lower() for f, (_, k) in best.items()}


def find_cycles(edges: list[tuple[str, str, str]],
                limit: int = 20) -> list[list[tuple[str, str, str]]]:
    """Elementary cycles of the directed graph ``edges`` (one per strongly connected
    component found by a DFS from each vertex, at most ``limit``), each as its edge list."""
    adj: dict[str, list[tuple[str, str]]] = {}
    for a, b, r in edges:
        adj.setdefault(a, []).append((b, r))
    comp = strong_components(adj)
    cycles: list[list[tuple[str, str, str]]] = []
    for members in comp:
        if len(cycles) >= limit:
            break
        start = min(members)
        cyc = _cycle_through(start, adj, members)
        if cyc:
            cycles.append(cyc)
    return cycles


def strong_components(adj: dict[str, list[tuple[str, str]]]) -> list[set[str]]:
    """Strongly connected components with a cycle (size > 1, or a self-loop): Tarjan,
    iterative."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[set[str]] = []
    counter = 0
    for root in sorted(adj):
        if root in index:
            continue
        work = [(root, 0)]
        while work:
            v, k = work.pop()
            if k == 0:
                index[v] = low[v] = counter
                counter += 1
                stack.append(v)
                on.add(v)
            succ = adj.get(v, [])
            if k < len(succ):
                work.append((v, k + 1))
                w = succ[k][0]
                if w not in index:
                    work.append((w, 0))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            if low[v] == index[v]:
                members: set[str] = set()
                while True:
                    w = stack.pop()
                    on.discard(w)
                    members.add(w)
                    if w == v:
                        break
                if len(members) > 1 or any(b == v for b, _ in adj.get(v, [])):
                    out.append(members)
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    return out


def _cycle_through(start: str, adj: dict[str, list[tuple[str, str]]],
                   members: set[str]) -> list[tuple[str, str, str]]:
    """A shortest cycle through ``start`` inside ``members`` (breadth-first)."""
    prev: dict[str, tuple[str, str]] = {}
    frontier = [start]
    seen = {start}
    while frontier:
        nxt: list[str] = []
        for v in frontier:
            for w, r in adj.get(v, []):
                if w not in members:
                    continue
                if w == start:
                    path = [(v, w, r)]
                    while v != start:
                        u, ru = prev[v]
                        path.append((u, v, ru))
                        v = u
                    return path[::-1]
                if w not in seen:
                    seen.add(w)
                    prev[w] = (v, r)
                    nxt.append(w)
        frontier = nxt
    return []

"""Pedestrian-crossing obstacles for controlled vehicles, people about to step on included.

A crossing is an obstacle (leader -1 row, :class:`~scenarios.sumo.context.ObstacleKind`
``PEDESTRIAN``, at the near edge of the crossing on the vehicle's path) when a person is within
``PED_WINDOW_M`` (along the crossing) of the point where the vehicle's path crosses it. Counted:

* a person on the crossing, at its lane position;
* a person on a walking area whose next edge is the crossing (``person.getNextEdge``), at the
  crossing's end that this walking area leads onto, unless the crossing's pedestrian light is
  red for it (then it waits). SUMO's pedestrians take a crossing with priority (a green
  pedestrian light, an unsignalised crossing) without waiting for a vehicle that is close, so
  a rule that saw only people already on the crossing showed the obstacle too late:
  intersection-v0, heavy, ``careless``, seed 0, t = 110.7 s: ``p.19`` stepped from
  ``:C_w3_0`` onto ``:C_c2_0`` 0.5 m ahead of the turning AV ``W2C.16`` (6.3 m/s, inside its
  stopping distance), which hit it at t = 111.2 s. Seen on the walking area (3.3 m before the
  crossing) the person was an obstacle 2.9 s earlier, with the AV 9 m before the crossing.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.scene import ObstacleRows

PED_WINDOW_M = 4.0
RED_FOR_PEDESTRIANS = "rs"  # a pedestrian light in these states keeps people off the crossing


@dataclass(frozen=True)
class CrossingEntry:
    """Where people on a walking area step onto a crossing."""

    crossing: str  # crossing edge id
    pos_m: float  # lane position on the crossing of the end this walking area leads onto
    tls: str  # traffic light of the pedestrian link ("" when unsignalised)
    link_index: int  # the pedestrian link's index in the light's state (-1: none)


def crossing_entries(net_file: Path) -> dict[str, dict[str, CrossingEntry]]:
    """walking area edge -> {crossing edge -> entry}, from the connections between walking
    areas and crossings of ``net_file`` in either direction (people walk a crossing both
    ways); the entry end is the crossing lane's end nearer the walking area's outline. The
    light is the one of the ``walkingarea -> crossing`` connection at either end."""
    root = ET.parse(net_file).getroot()
    shapes: dict[str, np.ndarray] = {}
    lengths: dict[str, float] = {}
    funcs: dict[str, str] = {}
    for edge in root.iter("edge"):
        func = edge.get("function", "normal")
        if func not in ("crossing", "walkingarea"):
            continue
        lane = edge.find("lane")
        if lane is None:
            continue
        eid = edge.get("id", "")
        funcs[eid] = func
        shapes[eid] = np.array([[float(c) for c in p.split(",")[:2]]
                                for p in lane.get("shape", "").split()], dtype=float)
        lengths[eid] = float(lane.get("length", "0"))
    pairs: set[tuple[str, str]] = set()
    light: dict[str, tuple[str, int]] = {}  # crossing -> its pedestrian light and link
    for con in root.iter("connection"):
        a, b = con.get("from", ""), con.get("to", "")
        if {funcs.get(a), funcs.get(b)} != {"walkingarea", "crossing"}:
            continue
        walk, cross = (a, b) if funcs[a] == "walkingarea" else (b, a)
        pairs.add((walk, cross))
        if con.get("tl") and walk == a:
            light[cross] = (con.get("tl", ""), int(con.get("linkIndex", "-1")))
    out: dict[str, dict[str, CrossingEntry]] = {}
    for walk, cross in sorted(pairs):
        area, line = shapes[walk], shapes[cross]
        d_start = float(np.min(np.linalg.norm(area - line[0], axis=1)))
        d_end = float(np.min(np.linalg.norm(area - line[-1], axis=1)))
        pos = 0.0 if d_start <= d_end else lengths[cross]
        tls, link = light.get(cross, ("", -1))
        out.setdefault(walk, {})[cross] = CrossingEntry(cross, pos, tls, link)
    return out


def people_near_crossings(sumo: Any, crossing_edges: tuple[str, ...],
                          entries: dict[str, dict[str, CrossingEntry]],
                          tls_state: Any) -> dict[str, np.ndarray]:
    """crossing edge -> positions (along the crossing) of the people on it and of the people
    about to step onto it from a walking area (at the entry end; not while their light is
    red). ``tls_state(tls_id)`` gives a light's current state string."""
    person = sumo.person
    found: dict[str, list[float]] = {}
    for c in crossing_edges:
        pids = sumo.edge.getLastStepPersonIDs(c)
        if pids:
            found[c] = [float(person.getLanePosition(p)) for p in pids]
    for walk, onto in entries.items():
        pids = sumo.edge.getLastStepPersonIDs(walk)
        for p in pids:
            entry = onto.get(person.getNextEdge(p))
            if entry is None:
                continue
            if (entry.tls and entry.link_index >= 0
                    and tls_state(entry.tls)[entry.link_index] in RED_FOR_PEDESTRIANS):
                continue
            found.setdefault(entry.crossing, []).append(entry.pos_m)
    return {c: np.array(v, dtype=float) for c, v in found.items()}


def pedestrian_rows(ped_pos: dict[str, np.ndarray],
                    crossings: dict[str, list[tuple[str, float, float]]],
                    path_ids: tuple[str, ...], ego: np.ndarray, code: np.ndarray,
                    d0: np.ndarray, rows: ObstacleRows, lookahead_m: float) -> None:
    """A ``PEDESTRIAN`` row per controlled vehicle ``ego`` and crossing ahead on its path
    (``crossings``: path -> [(crossing, near-edge offset on the path, crossing point along
    the crossing)]) with a person of ``ped_pos`` within ``PED_WINDOW_M`` of the point."""
    if not ped_pos:
        return
    for i in (int(k) for k in ego):
        for cid, s_path, s_cross in crossings.get(path_ids[code[i]], ()):
            gap = d0[i] + s_path
            peds = ped_pos.get(cid)
            if (peds is not None and 0.0 <= gap < lookahead_m
                    and bool(np.any(np.abs(peds - s_cross) < PED_WINDOW_M))):
                rows.add(i, -1, float(gap), ObstacleKind.PEDESTRIAN)

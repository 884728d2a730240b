"""Static junction geometry read once from a ``.net.xml``: internal paths, conflicts, crossings.

A *junction path* starts at an internal (``:``) vehicle lane and follows its internal successors
up to the next normal lane. For every pair of paths from different incoming lanes we store the
first point where they cross or merge (offset along each path, in m), and for every path the
offsets at which it crosses a pedestrian crossing. Pure Python/numpy; no SUMO needed.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from scenarios.sumo.pedestrians import CrossingEntry, crossing_entries

_MERGE_TOL_M = 0.5
DIVERGE_WIDTH_M = 2.5  # paths further apart than this no longer overlap (vehicle width + margin)


@dataclass
class NetInfo:
    lane_length: dict[str, float] = field(default_factory=dict)
    lane_speed_mps: dict[str, float] = field(default_factory=dict)  # speed limit
    edge_lanes: dict[str, int] = field(default_factory=dict)  # number of lanes per edge
    # internal lane -> concatenated polyline of its path (K, 2)
    path_shape: dict[str, np.ndarray] = field(default_factory=dict)
    # internal lane -> incoming normal lane of the connection it belongs to
    path_from: dict[str, str] = field(default_factory=dict)
    # internal lane -> normal lane its path leads to
    path_to: dict[str, str] = field(default_factory=dict)
    # internal lane -> list of (foe internal lane, offset on own path, offset on foe path)
    conflicts: dict[str, list[tuple[str, float, float]]] = field(default_factory=dict)
    # head internal lane -> [(internal lane b of another path from the same incoming lane,
    # offset from the shared start along b's path where b is DIVERGE_WIDTH_M away from ours)]
    diverging: dict[str, list[tuple[str, float]]] = field(default_factory=dict)
    # internal lane -> offset of its start from the start of its chain (0 for a head lane)
    chain_offset: dict[str, float] = field(default_factory=dict)
    # internal lane -> list of (crossing edge id, offset of the near edge of the crossing on
    # the path, offset of the path's crossing point along the crossing lane)
    crossings: dict[str, list[tuple[str, float, float]]] = field(default_factory=dict)
    crossing_edges: tuple[str, ...] = ()
    # walking area edge -> {crossing edge -> where its people step on} (pedestrians.py)
    crossing_entries: dict[str, dict[str, CrossingEntry]] = field(default_factory=dict)
    # dense forms for vectorised lookups: path ids, index, (P, P) offsets (NaN: no relation)
    path_ids: tuple[str, ...] = ()
    path_index: dict[str, int] = field(default_factory=dict)
    conf_s_ego: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    conf_s_foe: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    div_clear: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    chain_off: np.ndarray = field(default_factory=lambda: np.zeros(0))
    # normal lane -> edges it has a connection to (a lane missing from it is a dead end)
    lane_next_edges: dict[str, frozenset[str]] = field(default_factory=dict)
    # head internal lane (via) of a connection -> its static link state (``state`` attribute)
    link_state: dict[str, str] = field(default_factory=dict)
    # head internal lane of a signalised connection -> (traffic light id, link index)
    link_tls: dict[str, tuple[str, int]] = field(default_factory=dict)
    tls_ids: tuple[str, ...] = ()


def _shape(text: str) -> np.ndarray:
    return np.array([[float(c) for c in p.split(",")[:2]] for p in text.split()], dtype=float)


def _cumlen(shape: np.ndarray) -> np.ndarray:
    seg = np.linalg.norm(np.diff(shape, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def first_intersection(a: np.ndarray, b: np.ndarray) -> tuple[float, float] | None:
    """Offsets (along a, along b) of the first crossing of polylines a and b, or None."""
    p, r = a[:-1], np.diff(a, axis=0)  # (n, 2)
    q, s = b[:-1], np.diff(b, axis=0)  # (m, 2)
    rxs = r[:, None, 0] * s[None, :, 1] - r[:, None, 1] * s[None, :, 0]
    qp = q[None, :, :] - p[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[None, :, 1] - qp[..., 1] * s[None, :, 0]) / rxs
        u = (qp[..., 0] * r[:, None, 1] - qp[..., 1] * r[:, None, 0]) / rxs
    ok = (np.abs(rxs) > 1e-12) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
    if not ok.any():
        return None
    ca, cb = _cumlen(a), _cumlen(b)
    la = np.linalg.norm(r, axis=1)
    lb = np.linalg.norm(s, axis=1)
    sa = ca[:-1, None] + t * la[:, None]
    sb = cb[None, :-1] + u * lb[None, :]
    sa = np.where(ok, sa, np.inf)
    k = np.unravel_index(int(np.argmin(sa)), sa.shape)
    return float(sa[k]), float(sb[k])


def _resample(shape: np.ndarray, step: float = 0.25) -> np.ndarray:
    cum = _cumlen(shape)
    s = np.arange(0.0, cum[-1] + step, step)
    return np.stack([np.interp(s, cum, shape[:, 0]), np.interp(s, cum, shape[:, 1])], axis=1)


def diverge_offset(a: np.ndarray, b: np.ndarray, width: float = DIVERGE_WIDTH_M) -> float:
    """First offset along b (from their shared start) where b is ``width`` away from a."""
    pa, pb = _resample(a), _resample(b)
    d = np.min(np.linalg.norm(pb[:, None, :] - pa[None, :, :], axis=2), axis=1)
    far = np.flatnonzero(d > width)
    return float(far[0] * 0.25) if far.size else float(_cumlen(b)[-1])


def load_netinfo(net_file: Path) -> NetInfo:
    root = ET.parse(net_file).getroot()
    info = NetInfo()
    lane_shape: dict[str, np.ndarray] = {}
    crossing_lanes: dict[str, tuple[np.ndarray, float]] = {}
    internal_vehicle_lanes: list[str] = []
    for edge in root.iter("edge"):
        func = edge.get("function", "normal")
        for lane in edge.iter("lane"):
            lid = lane.get("id", "")
            info.lane_length[lid] = float(lane.get("length", "0"))
            info.lane_speed_mps[lid] = float(lane.get("speed", "13.89"))
            info.edge_lanes[edge.get("id", "")] = info.edge_lanes.get(edge.get("id", ""), 0) + 1
            lane_shape[lid] = _shape(lane.get("shape", ""))
            if func == "crossing":
                crossing_lanes[edge.get("id", "")] = (lane_shape[lid],
                                                      float(lane.get("width", "4.0")))
            elif func == "internal" and lane.get("allow") != "pedestrian":
                internal_vehicle_lanes.append(lid)
    info.crossing_edges = tuple(sorted(crossing_lanes))
    info.crossing_entries = crossing_entries(net_file)
    info.tls_ids = tuple(sorted({t.get("id", "") for t in root.iter("tlLogic")}))
    nxt: dict[str, str] = {}
    nxt_edges: dict[str, set[str]] = {}
    for con in root.iter("connection"):
        frm, via = con.get("from", ""), con.get("via")
        from_lane = f"{frm}_{con.get('fromLane')}"
        to_lane = f"{con.get('to')}_{con.get('toLane')}"
        if frm.startswith(":"):
            if via:
                nxt[from_lane] = via
            continue
        if via:
            info.path_from[via] = from_lane
            info.path_to[via] = to_lane
            info.link_state[via] = con.get("state", "M")
            if con.get("tl"):
                info.link_tls[via] = (con.get("tl", ""), int(con.get("linkIndex", "-1")))
        nxt_edges.setdefault(from_lane, set()).add(to_lane.rsplit("_", 1)[0])
    info.lane_next_edges = {k: frozenset(v) for k, v in nxt_edges.items()}
    heads = [lid for lid in internal_vehicle_lanes if lid in info.path_from]
    for lid in internal_vehicle_lanes:
        chain = [lid]
        while chain[-1] in nxt and len(chain) < 8:
            chain.append(nxt[chain[-1]])
        if lid in heads:
            off = 0.0
            for c in chain:
                info.chain_offset[c] = off
                off += float(_cumlen(lane_shape[c])[-1])
        parts = [lane_shape[c] for c in chain]
        info.path_shape[lid] = np.concatenate([parts[0], *[p[1:] for p in parts[1:]]])
    # chained lanes inherit the incoming lane of their chain head
    for head, tail in list(nxt.items()):
        if head in info.path_from:
            cur = tail
            while cur:
                info.path_from.setdefault(cur, info.path_from[head])
                info.path_to.setdefault(cur, info.path_to[head])
                cur = nxt.get(cur, "")
    lanes = sorted(info.path_shape)
    for a in lanes:
        info.conflicts[a] = []
        info.crossings[a] = []
        info.diverging[a] = []
        sa = info.path_shape[a]
        for b in lanes:
            if a == b:
                continue
            if info.path_from.get(a) == info.path_from.get(b):
                continue
            sb = info.path_shape[b]
            if np.linalg.norm(sa[-1] - sb[-1]) < _MERGE_TOL_M:  # merge into the same lane
                info.conflicts[a].append((b, float(_cumlen(sa)[-1]), float(_cumlen(sb)[-1])))
                continue
            hit = first_intersection(sa, sb)
            if hit is not None:
                info.conflicts[a].append((b, hit[0], hit[1]))
        for cid, (cshape, width) in crossing_lanes.items():
            hit = first_intersection(sa, cshape)
            if hit is not None:
                info.crossings[a].append((cid, max(0.0, hit[0] - width / 2.0), hit[1]))
    head_of = {c: h for h in heads for c in _chain(h, nxt)}
    for a in heads:
        for h in heads:
            if h == a or info.path_from[h] != info.path_from[a]:
                continue
            clear = diverge_offset(info.path_shape[a], info.path_shape[h])
            info.diverging[a] += [(c, clear) for c, hh in head_of.items() if hh == h]
    from scenarios.sumo.foes import add_separated_conflicts

    add_separated_conflicts(info, net_file)  # SUMO's foes that the geometry keeps apart
    _densify(info)
    return info


def _densify(info: NetInfo) -> None:
    ids = tuple(sorted(info.path_shape))
    idx = {p: k for k, p in enumerate(ids)}
    n = len(ids)
    se, sf, dc = (np.full((n, n), np.nan) for _ in range(3))
    for a, rows in info.conflicts.items():
        for b, s_a, s_b in rows:
            se[idx[a], idx[b]], sf[idx[a], idx[b]] = s_a, s_b
    for a, drows in info.diverging.items():
        for b, clear in drows:
            dc[idx[a], idx[b]] = clear
    info.path_ids, info.path_index = ids, idx
    info.conf_s_ego, info.conf_s_foe, info.div_clear = se, sf, dc
    info.chain_off = np.array([info.chain_offset.get(p, 0.0) for p in ids], dtype=float)


def _chain(head: str, nxt: dict[str, str]) -> list[str]:
    chain = [head]
    while chain[-1] in nxt and len(chain) < 8:
        chain.append(nxt[chain[-1]])
    return chain

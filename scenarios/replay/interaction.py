"""INTERACTION dataset: track CSV (``vehicle_tracks_*.csv``) and its Lanelet2 ``.osm`` map.

Track columns: track_id, frame_id, timestamp_ms, agent_type, x, y, vx, vy, psi_rad, length,
width (m, m/s, rad, ms; 100 ms frames). Time comes from timestamp_ms; frame_id must agree
with it. Pedestrian/bicycle tracks (``pedestrian_tracks_*`` or agent_type other than car /
truck) are not vehicles: they are dropped and counted.

Lanelet2 maps give nodes in latitude/longitude (or ``local_x``/``local_y`` tags); the
INTERACTION scripts project them with UTM about the origin (0, 0) and subtract the origin's
projection, which :func:`utm_xy` reproduces (WGS84, Snyder's series, within 1 cm across a zone).
Lanelets are ``relation type=lanelet`` with ``left``/``right`` way members; a lanelet's
direction is the one with its left bound on the left (Lanelet2 may store the ways in either
order). Successors share the bounds' end nodes; neighbours share a bound way.
"""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from scenarios.replay import safe_xml
from scenarios.replay.lanemap import Lanelet, LaneMap
from scenarios.replay.table import (
    ReplayFormatError,
    Trajectories,
    check_plausible,
    check_speed_units,
    check_time_order,
    csv_header,
    csv_records,
    sorted_table,
    unit_factors,
    vehicle_order,
)

FloatArray = NDArray[np.float64]
INTERACTION_COLUMNS: tuple[str, ...] = (
    "track_id", "frame_id", "timestamp_ms", "agent_type", "x", "y", "vx", "vy", "psi_rad",
    "length", "width")
VEHICLE_TYPES = ("car", "truck", "bus", "van")
FRAME_MS = 100
#: The units of the INTERACTION format (timestamps are milliseconds whatever ``units`` says).
INTERACTION_UNITS = {"length": "m", "speed": "m/s"}
_PLAUSIBLE_COLUMNS = {"length_m": "length", "width_m": "width", "speed_mps": "vx/vy"}
_A, _F, _K0 = 6378137.0, 1.0 / 298.257223563, 0.9996  # WGS84, UTM scale


def utm_xy(lat_deg: FloatArray, lon_deg: FloatArray, zone: int) -> FloatArray:
    """(S, 2) UTM easting/northing [m] of WGS84 coordinates in ``zone`` (no false offsets
    removed; only differences are used)."""
    e2 = _F * (2.0 - _F)
    ep2 = e2 / (1.0 - e2)
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    lon0 = math.radians((zone - 1) * 6 - 180 + 3)
    n = _A / np.sqrt(1.0 - e2 * np.sin(lat) ** 2)
    t = np.tan(lat) ** 2
    c = ep2 * np.cos(lat) ** 2
    a = np.cos(lat) * (lon - lon0)
    m = _A * ((1 - e2 / 4 - 3 * e2**2 / 64 - 5 * e2**3 / 256) * lat
              - (3 * e2 / 8 + 3 * e2**2 / 32 + 45 * e2**3 / 1024) * np.sin(2 * lat)
              + (15 * e2**2 / 256 + 45 * e2**3 / 1024) * np.sin(4 * lat)
              - (35 * e2**3 / 3072) * np.sin(6 * lat))
    x = _K0 * n * (a + (1 - t + c) * a**3 / 6 + (5 - 18 * t + t * t + 72 * c - 58 * ep2)
                   * a**5 / 120) + 500000.0
    y = _K0 * (m + n * np.tan(lat) * (a * a / 2 + (5 - t + 9 * c + 4 * c * c) * a**4 / 24
                                      + (61 - 58 * t + t * t + 600 * c - 330 * ep2)
                                      * a**6 / 720))
    return np.stack([x, y], axis=-1)


def load_lanelet2_osm(path: Path | str, origin_deg: tuple[float, float] = (0.0, 0.0)
                      ) -> LaneMap:
    """Lanelets of a Lanelet2 OSM file in the local frame of the INTERACTION recordings."""
    path = Path(path)
    root = safe_xml.parse(path)
    if root.tag != "osm":
        raise ReplayFormatError(f"{path}: root element is <{root.tag}>, expected <osm>")
    zone = math.floor((origin_deg[1] + 180.0) / 6.0) + 1
    ref = utm_xy(np.array([origin_deg[0]]), np.array([origin_deg[1]]), zone)[0]
    nodes: dict[str, FloatArray] = {}
    for node in root.findall("node"):
        nid = str(node.get("id"))
        tags = {t.get("k"): t.get("v") for t in node.findall("tag")}
        try:
            if "local_x" in tags and "local_y" in tags:
                nodes[nid] = np.array([float(str(tags["local_x"])), float(str(tags["local_y"]))])
            else:
                lat, lon = float(node.get("lat", "")), float(node.get("lon", ""))
                nodes[nid] = utm_xy(np.array([lat]), np.array([lon]), zone)[0] - ref
        except ValueError:
            raise ReplayFormatError(f"{path}: node {nid}, field lat/lon: not a number") from None
    ways: dict[str, list[str]] = {}
    for way in root.findall("way"):
        wid = str(way.get("id"))
        refs = [str(nd.get("ref")) for nd in way.findall("nd")]
        for r in refs:
            if r not in nodes:
                raise ReplayFormatError(f"{path}: way {wid}, field nd: node {r} does not exist")
        ways[wid] = refs
    raw: list[tuple[str, list[str], list[str], str]] = []
    for rel in root.findall("relation"):
        tags = {t.get("k"): t.get("v") for t in rel.findall("tag")}
        if tags.get("type") != "lanelet":
            continue
        rid = str(rel.get("id"))
        bound = {m.get("role"): str(m.get("ref")) for m in rel.findall("member")}
        for role in ("left", "right"):
            if bound.get(role) not in ways:
                raise ReplayFormatError(f"{path}: relation {rid}, member role={role}: no such "
                                        "way")
        left, right = list(ways[bound["left"]]), list(ways[bound["right"]])
        lxy = np.array([nodes[r] for r in left])
        rxy = np.array([nodes[r] for r in right])
        if np.dot(lxy[-1] - lxy[0], rxy[-1] - rxy[0]) < 0.0:
            right, rxy = right[::-1], rxy[::-1]  # bounds stored in opposite orders
        d = (lxy[-1] - lxy[0]) + (rxy[-1] - rxy[0])
        across = lxy.mean(axis=0) - rxy.mean(axis=0)
        if d[0] * across[1] - d[1] * across[0] < 0.0:  # left bound on the right: reverse
            left, right = left[::-1], right[::-1]
        raw.append((rid, left, right, str(tags.get("subtype", ""))))
    if not raw:
        raise ReplayFormatError(f"{path}: no relation with type=lanelet")
    starts = {rid: (left[0], right[0]) for rid, left, right, _ in raw}
    ends = {rid: (left[-1], right[-1]) for rid, left, right, _ in raw}
    lanelets = []
    for rid, left, right, kind in raw:
        succ = tuple(o for o in starts if o != rid and starts[o] == ends[rid])
        pred = tuple(o for o in ends if o != rid and ends[o] == starts[rid])
        # a neighbour in the same direction shares a bound way in the same node order
        adj_left = next((o for o, ol, orr, _ in raw if o != rid and orr == left), "")
        adj_right = next((o for o, ol, orr, _ in raw if o != rid and ol == right), "")
        lanelets.append(Lanelet(rid, np.array([nodes[r] for r in left]),
                                np.array([nodes[r] for r in right]), succ, pred, adj_left,
                                adj_right, kind))
    return LaneMap(lanelets)


def load_interaction_csv(path: Path | str, lane_map: LaneMap | None = None,
                         scenario_type: str = "", units: dict[str, str] | None = None
                         ) -> Trajectories:
    """Read one INTERACTION track file; with ``lane_map`` each state gets its lanelet;
    ``units`` (quantity -> unit, :data:`scenarios.replay.table.UNITS`) for a file whose
    lengths or speeds are not in m and m/s."""
    path = Path(path)
    unit, factor = unit_factors(INTERACTION_UNITS, units)
    to_m, to_mps = factor["length"], factor["speed"]
    with path.open(newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        header = csv_header(path, reader) or []
        if not header:
            raise ReplayFormatError(f"{path}: row 1: empty file, expected the INTERACTION "
                                    "header")
        missing = [c for c in INTERACTION_COLUMNS if c not in header]
        if missing:
            raise ReplayFormatError(f"{path}: row 1 (header): missing column(s) {missing}")
        col = {c: header.index(c) for c in INTERACTION_COLUMNS}
        rows: dict[str, list[object]] = {k: [] for k in (
            "vehicle_id", "step", "x_m", "y_m", "heading_rad", "speed_mps", "accel_mps2",
            "length_m", "width_m", "lane", "source_row")}
        dropped: dict[str, int] = {}
        by_track: dict[str, tuple[list[int], list[float]]] = {}
        for line, record in csv_records(path, reader, len(header), dropped):
            agent = record[col["agent_type"]].strip()
            if agent not in VEHICLE_TYPES:
                reason = f"agent_type {agent!r} (not a vehicle)"
                dropped[reason] = dropped.get(reason, 0) + 1
                continue
            v = {}
            for c in INTERACTION_COLUMNS:
                if c in ("agent_type", "track_id"):
                    continue
                try:
                    v[c] = float(record[col[c]])
                except ValueError:
                    raise ReplayFormatError(f"{path}: row {line}, column {c}: "
                                            f"{record[col[c]]!r} is not a number") from None
                if not math.isfinite(v[c]):
                    raise ReplayFormatError(f"{path}: row {line}, column {c}: "
                                            f"{record[col[c]]!r} is not finite")
            ms, frame = v["timestamp_ms"], v["frame_id"]
            if ms != round(ms) or round(ms) % FRAME_MS:
                raise ReplayFormatError(f"{path}: row {line}, column timestamp_ms: {ms:g} is "
                                        f"not a multiple of {FRAME_MS} ms (wrong units?)")
            step = round(ms) // FRAME_MS
            if frame != step:
                raise ReplayFormatError(f"{path}: row {line}, column frame_id: {frame:g} does "
                                        f"not match timestamp_ms {ms:g} (frame = ms / "
                                        f"{FRAME_MS})")
            tid = record[col["track_id"]].strip()
            lines, times = by_track.setdefault(tid, ([], []))
            lines.append(line)
            times.append(ms)
            rows["vehicle_id"].append(tid)
            rows["step"].append(step)
            rows["x_m"].append(v["x"] * to_m)
            rows["y_m"].append(v["y"] * to_m)
            rows["heading_rad"].append(v["psi_rad"])
            rows["speed_mps"].append(math.hypot(v["vx"], v["vy"]) * to_mps)
            rows["accel_mps2"].append(0.0)
            rows["length_m"].append(v["length"] * to_m)
            rows["width_m"].append(v["width"] * to_m)
            rows["lane"].append("")
            rows["source_row"].append(line)
    if not rows["step"]:
        raise ReplayFormatError(f"{path}: no vehicle rows after the header")
    for tid, (lines, times) in by_track.items():
        check_time_order(str(path), f"track {tid}", lines, times, "timestamp_ms")
    if lane_map is not None:
        xy = np.stack([np.asarray(rows["x_m"], dtype=float),
                       np.asarray(rows["y_m"], dtype=float)], axis=1)
        rows["lane"] = list(lane_map.locate(xy, np.asarray(rows["heading_rad"], dtype=float)))
    table = sorted_table(rows, dt_s=FRAME_MS / 1000.0, source=str(path),
                         scenario_type=scenario_type or "INTERACTION", dropped=dropped,
                         id_column="track_id", step_column="timestamp_ms")
    check_plausible(table, _PLAUSIBLE_COLUMNS, unit)  # accelerations are derived: not checked
    check_speed_units(table, "vx/vy", unit["speed"])
    return _with_accel(table)


def _with_accel(t: Trajectories) -> Trajectories:
    """INTERACTION has no acceleration column: the speed change to the next state (the
    previous one for a track's last state) over the step."""
    order = vehicle_order(t)
    ids = np.asarray(t.vehicle_id)[order]
    same = (ids[1:] == ids[:-1]) & (np.diff(t.step[order]) == 1)
    dv = np.diff(t.speed_mps[order]) / t.dt_s
    accel = np.zeros(t.n_rows)
    fwd = np.where(same, dv, np.nan)
    # row k of ``order``: forward difference if the next state follows, else backward
    val = np.concatenate([fwd, [np.nan]])
    back = np.concatenate([[np.nan], fwd])
    val = np.where(np.isnan(val), back, val)
    accel[order] = np.nan_to_num(val, nan=0.0)
    return replace(t, accel_mps2=accel)

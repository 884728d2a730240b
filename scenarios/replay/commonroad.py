"""CommonRoad scenario XML (2018b and 2020a) to :class:`Trajectories` and lanelet polygons,
parsed with ``defusedxml`` (entity expansion refused, :mod:`scenarios.replay.safe_xml`; no
commonroad-io needed). Quantities are SI by the format; ``units`` overrides the speeds' and
accelerations'.

Dynamic obstacles are ``<dynamicObstacle>`` (2020a) or ``<obstacle>`` with
``<role>dynamic</role>`` (2018b); their initial state and trajectory states give position
(rectangle centre), orientation, time step, velocity and acceleration. Each state's lane is
the lanelet whose polygon (left bound + reversed right bound) contains the position (the one
best aligned with the vehicle's heading where lanelets overlap). Successors, predecessors and
same-direction neighbours (``<adjacentLeft drivingDir="same">``) give the lane topology.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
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
    sorted_table,
    unit_factors,
)

#: The units of the CommonRoad format that ``units`` may override (positions, sizes and the
#: lanelet map are metres by the format, and one map serves every obstacle).
COMMONROAD_UNITS = {"speed": "m/s", "accel": "m/s2"}
_PLAUSIBLE_COLUMNS = {"length_m": "shape/rectangle/length", "width_m": "shape/rectangle/width",
                      "speed_mps": "velocity/exact", "accel_mps2": "acceleration/exact"}

FloatArray = NDArray[np.float64]


def _float(path: Path, where: str, elem: ET.Element | None, tag: str) -> float:
    node = None if elem is None else elem.find(tag)
    text = None if node is None else node.text
    if text is None:
        raise ReplayFormatError(f"{path}: {where}: missing <{tag}>")
    try:
        value = float(text)
    except ValueError:
        raise ReplayFormatError(f"{path}: {where}, field {tag}: {text!r} is not a number") from None
    if not np.isfinite(value):
        raise ReplayFormatError(f"{path}: {where}, field {tag}: {text!r} is not finite")
    return value


def _points(path: Path, where: str, bound: ET.Element | None) -> FloatArray:
    if bound is None:
        raise ReplayFormatError(f"{path}: {where}: missing bound")
    pts = [(_float(path, where, p, "x"), _float(path, where, p, "y"))
           for p in bound.findall("point")]
    if len(pts) < 2:
        raise ReplayFormatError(f"{path}: {where}: a bound needs at least 2 points")
    return np.asarray(pts, dtype=float)


def _lanelet(path: Path, el: ET.Element) -> Lanelet:
    lid = str(el.get("id"))
    where = f"lanelet {lid}"

    def same_dir(tag: str) -> str:
        node = el.find(tag)
        if node is None or node.get("drivingDir", "same") != "same":
            return ""
        return str(node.get("ref", ""))

    return Lanelet(
        lid, _points(path, where, el.find("leftBound")),
        _points(path, where, el.find("rightBound")),
        successors=tuple(str(n.get("ref")) for n in el.findall("successor")),
        predecessors=tuple(str(n.get("ref")) for n in el.findall("predecessor")),
        adjacent_left=same_dir("adjacentLeft"), adjacent_right=same_dir("adjacentRight"),
        kind=" ".join((n.text or "").strip() for n in el.findall("laneletType")).strip())


#: Road type of the NGSIM sites by the location part of a CommonRoad benchmark id, for files
#: without ``<scenarioTags>`` (format 2018b).
NGSIM_SITES = {"US101": "highway", "I80": "highway", "Lanker": "urban intersection",
               "Peach": "urban intersection"}


def scenario_type(tags: tuple[str, ...], benchmark_id: str = "") -> str:
    """"highway", "urban intersection" or "other", from the tags, else the benchmark id."""
    if "highway" in tags or "interstate" in tags:
        return "highway"
    if "intersection" in tags or "urban" in tags:
        return "urban intersection"
    parts = benchmark_id.split("_")
    site = parts[1].split("-")[0] if len(parts) > 1 else ""
    return NGSIM_SITES.get(site, "other")


def load_commonroad(path: Path | str, units: dict[str, str] | None = None
                    ) -> tuple[Trajectories, LaneMap]:
    """Read one scenario file: its trajectories and its lane map (``units``: quantity ->
    unit, :data:`scenarios.replay.table.UNITS`, for a file not in SI)."""
    path = Path(path)
    unit, factor = unit_factors(COMMONROAD_UNITS, units)
    root = safe_xml.parse(path)
    if root.tag != "commonRoad":
        raise ReplayFormatError(f"{path}: root element is <{root.tag}>, expected <commonRoad>")
    try:
        dt_s = float(root.get("timeStepSize", ""))
    except ValueError:
        raise ReplayFormatError(f"{path}: <commonRoad> attribute timeStepSize is missing or "
                                "not a number") from None
    if not 0.0 < dt_s <= 10.0:
        raise ReplayFormatError(f"{path}: <commonRoad> attribute timeStepSize = {dt_s} is not a "
                                "step in seconds (0 < dt <= 10)")
    tags_node = root.find("scenarioTags")
    tags = (tuple(child.tag for child in tags_node) if tags_node is not None
            else tuple(root.get("tags", "").split()))  # 2018b: a root attribute
    lane_map = LaneMap([_lanelet(path, el) for el in root.findall("lanelet")])
    obstacles = root.findall("dynamicObstacle") + [
        el for el in root.findall("obstacle") if (el.findtext("role") or "").strip() == "dynamic"]
    rows: dict[str, list[object]] = {k: [] for k in (
        "vehicle_id", "step", "x_m", "y_m", "heading_rad", "speed_mps", "accel_mps2",
        "length_m", "width_m", "lane", "source_row")}
    dropped: dict[str, int] = {}
    state_no = 0
    for obs in obstacles:
        vid = str(obs.get("id"))
        kind = (obs.findtext("type") or "").strip()
        rect = obs.find("shape/rectangle")
        states = [obs.find("initialState"), *obs.findall("trajectory/state")]
        if kind in ("pedestrian", "bicycle") or rect is None:
            reason = (f"obstacle of type {kind} (not a vehicle)" if rect is not None
                      else "obstacle without a rectangle shape")
            dropped[reason] = dropped.get(reason, 0) + len(states)
            continue
        length = _float(path, f"obstacle {vid} shape", rect, "length")
        width = _float(path, f"obstacle {vid} shape", rect, "width")
        times: list[float] = []
        numbers: list[int] = []
        for k, st in enumerate(states):
            where = f"obstacle {vid} state {k}"
            if st is None:
                raise ReplayFormatError(f"{path}: obstacle {vid}: missing <initialState>")
            state_no += 1
            step = _float(path, where, st, "time/exact")
            times.append(step)
            numbers.append(k)
            speed = _float(path, where, st, "velocity/exact")
            if speed < -0.5:  # CommonRoad speeds are signed along the heading
                raise ReplayFormatError(f"{path}: {where}, field velocity/exact: {speed} m/s: "
                                        "reversing is not supported")
            rows["vehicle_id"].append(vid)
            rows["step"].append(round(step))
            rows["x_m"].append(_float(path, where, st, "position/point/x"))
            rows["y_m"].append(_float(path, where, st, "position/point/y"))
            rows["heading_rad"].append(_float(path, where, st, "orientation/exact"))
            rows["speed_mps"].append(max(speed, 0.0))
            accel = st.find("acceleration/exact")
            rows["accel_mps2"].append(
                _float(path, where, st, "acceleration/exact") if accel is not None else 0.0)
            rows["length_m"].append(length)
            rows["width_m"].append(width)
            rows["lane"].append("")
            rows["source_row"].append(state_no)
        check_time_order(str(path), f"obstacle {vid}", [state_no - len(times) + 1 + k
                                                        for k in numbers], times, "time/exact")
    if not rows["step"]:
        raise ReplayFormatError(f"{path}: no dynamic obstacles")
    xy = np.stack([np.asarray(rows["x_m"], dtype=float), np.asarray(rows["y_m"], dtype=float)],
                  axis=1)
    rows["lane"] = list(lane_map.locate(xy, np.asarray(rows["heading_rad"], dtype=float)))
    kind_of_road = scenario_type(tags, root.get("benchmarkID", ""))
    table = sorted_table(rows, dt_s=dt_s, source=str(path), scenario_type=kind_of_road,
                         tags=tags, dropped=dropped, id_column="obstacle id",
                         step_column="time/exact")
    if factor != {q: 1.0 for q in factor}:
        table = _scaled(table, factor)
    check_plausible(table, _PLAUSIBLE_COLUMNS, {**unit, "length": "m"})
    check_speed_units(table, "velocity/exact", unit["speed"])
    return table, lane_map


def _scaled(t: Trajectories, factor: dict[str, float]) -> Trajectories:
    from dataclasses import replace

    return replace(t, speed_mps=t.speed_mps * factor["speed"],
                   accel_mps2=t.accel_mps2 * factor["accel"])

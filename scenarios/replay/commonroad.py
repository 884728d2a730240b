"""CommonRoad scenario XML (2018b and 2020a) to :class:`Trajectories` and lanelet polygons,
with the standard library's ``xml.etree`` (no commonroad-io needed).

Dynamic obstacles are ``<dynamicObstacle>`` (2020a) or ``<obstacle>`` with
``<role>dynamic</role>`` (2018b); their initial state and trajectory states give position
(rectangle centre), orientation, time step, velocity and acceleration. Each state's lane is
the lanelet whose polygon (left bound + reversed right bound) contains the position.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from scenarios.replay.table import ReplayFormatError, Trajectories, sorted_table

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Lanelet:
    id: str
    polygon_m: FloatArray
    """(P, 2) left bound followed by the reversed right bound."""


def _float(path: Path, where: str, elem: ET.Element | None, tag: str) -> float:
    node = None if elem is None else elem.find(tag)
    text = None if node is None else node.text
    if text is None:
        raise ReplayFormatError(f"{path}: {where}: missing <{tag}>")
    try:
        return float(text)
    except ValueError:
        raise ReplayFormatError(f"{path}: {where}, field {tag}: {text!r} is not a number") from None


def _points(path: Path, where: str, bound: ET.Element | None) -> FloatArray:
    if bound is None:
        raise ReplayFormatError(f"{path}: {where}: missing bound")
    pts = [(_float(path, where, p, "x"), _float(path, where, p, "y"))
           for p in bound.findall("point")]
    if len(pts) < 2:
        raise ReplayFormatError(f"{path}: {where}: a bound needs at least 2 points")
    return np.asarray(pts, dtype=float)


def inside(polygon: FloatArray, xy: FloatArray) -> NDArray[np.bool_]:
    """(S,) even-odd ray-casting test of points (S, 2) against one polygon."""
    x, y = xy[:, 0:1], xy[:, 1:2]
    a, b = polygon, np.roll(polygon, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return np.asarray((crosses & (x < at)).sum(axis=1) % 2 == 1)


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


def load_commonroad(path: Path | str) -> tuple[Trajectories, list[Lanelet]]:
    """Read one scenario file."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise ReplayFormatError(f"{path}: not well-formed XML ({err})") from None
    if root.tag != "commonRoad":
        raise ReplayFormatError(f"{path}: root element is <{root.tag}>, expected <commonRoad>")
    try:
        dt_s = float(root.get("timeStepSize", ""))
    except ValueError:
        raise ReplayFormatError(f"{path}: <commonRoad> attribute timeStepSize is missing or "
                                "not a number") from None
    tags_node = root.find("scenarioTags")
    tags = (tuple(child.tag for child in tags_node) if tags_node is not None
            else tuple(root.get("tags", "").split()))  # 2018b: a root attribute
    lanelets = [Lanelet(str(el.get("id")), np.concatenate([
        _points(path, f"lanelet {el.get('id')}", el.find("leftBound")),
        _points(path, f"lanelet {el.get('id')}", el.find("rightBound"))[::-1]]))
        for el in root.findall("lanelet")]
    obstacles = root.findall("dynamicObstacle") + [
        el for el in root.findall("obstacle") if (el.findtext("role") or "").strip() == "dynamic"]
    rows: dict[str, list[object]] = {k: [] for k in (
        "vehicle_id", "step", "x_m", "y_m", "heading_rad", "speed_mps", "accel_mps2",
        "length_m", "width_m", "lane")}
    for obs in obstacles:
        vid = str(obs.get("id"))
        rect = obs.find("shape/rectangle")
        length = _float(path, f"obstacle {vid} shape", rect, "length")
        width = _float(path, f"obstacle {vid} shape", rect, "width")
        states = [obs.find("initialState"), *obs.findall("trajectory/state")]
        for k, st in enumerate(states):
            where = f"obstacle {vid} state {k}"
            if st is None:
                raise ReplayFormatError(f"{path}: obstacle {vid}: missing <initialState>")
            step = _float(path, where, st, "time/exact")
            rows["vehicle_id"].append(vid)
            rows["step"].append(round(step))
            rows["x_m"].append(_float(path, where, st, "position/point/x"))
            rows["y_m"].append(_float(path, where, st, "position/point/y"))
            rows["heading_rad"].append(_float(path, where, st, "orientation/exact"))
            rows["speed_mps"].append(_float(path, where, st, "velocity/exact"))
            accel = st.find("acceleration/exact")
            rows["accel_mps2"].append(
                _float(path, where, st, "acceleration/exact") if accel is not None else 0.0)
            rows["length_m"].append(length)
            rows["width_m"].append(width)
            rows["lane"].append("")
    if not rows["step"]:
        raise ReplayFormatError(f"{path}: no dynamic obstacles")
    xy = np.stack([np.asarray(rows["x_m"], dtype=float), np.asarray(rows["y_m"], dtype=float)],
                  axis=1)
    lane = np.full(xy.shape[0], "", dtype=object)
    for ll in lanelets:  # first lanelet containing the point wins
        free = lane == ""
        lane[free & inside(ll.polygon_m, xy)] = ll.id
    rows["lane"] = list(lane)
    kind = scenario_type(tags, root.get("benchmarkID", ""))
    table = sorted_table(rows, dt_s=dt_s, source=str(path), scenario_type=kind,
                         tags=tags)
    return table, lanelets

"""Raw NGSIM trajectory CSV (the 25-column US DOT / data.gov schema) to :class:`Trajectories`.

Local_X (lateral), Local_Y (along the road), v_length, v_Width are feet; v_Vel ft/s, v_Acc
ft/s^2; converted to SI. Time comes from Frame_ID (0.1 s steps; Global_Time is not a usable
epoch in the public exports). Rows may come in any order. NGSIM gives no heading: it is taken
from each vehicle's successive positions (the road direction, +Local_Y, for a vehicle's first
state or while it stands).

NGSIM reuses Vehicle_IDs: rows whose ``Global_Time - 100 ms * Frame_ID`` differs come from
differently numbered frame sequences, and a vehicle of the k-th such sequence (k > 0, by
increasing offset) gets the id ``"<Vehicle_ID>#k"`` so that two vehicles never share one.
"""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from scenarios.replay.table import ReplayFormatError, Trajectories, sorted_table

FEET_M = 0.3048
NGSIM_DT_S = 0.1
NGSIM_COLUMNS: tuple[str, ...] = (
    "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y", "Global_X",
    "Global_Y", "v_length", "v_Width", "v_Class", "v_Vel", "v_Acc", "Lane_ID", "O_Zone",
    "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement", "Preceding", "Following",
    "Space_Headway", "Time_Headway", "Location")
_NEEDED = ("Vehicle_ID", "Frame_ID", "Global_Time", "Local_X", "Local_Y", "v_length", "v_Width",
           "v_Vel",
           "v_Acc", "Lane_ID")


def _number(path: Path, line: int, column: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ReplayFormatError(f"{path}: row {line}, column {column}: {text!r} is not a "
                                "number") from None
    if not math.isfinite(value):
        raise ReplayFormatError(f"{path}: row {line}, column {column}: {text!r} is not finite")
    return value


def load_ngsim_csv(path: Path | str, scenario_type: str = "") -> Trajectories:
    """Read one NGSIM CSV; ``scenario_type`` defaults to "urban arterial (<Location>)" or
    "freeway (<Location>)" for us-101 / i-80."""
    path = Path(path)
    with path.open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            raise ReplayFormatError(f"{path}: row 1: empty file, expected the NGSIM header")
        header = [h.strip() for h in header]
        missing = [c for c in NGSIM_COLUMNS if c not in header]
        if missing:
            raise ReplayFormatError(f"{path}: row 1 (header): missing column(s) {missing}")
        where = {c: header.index(c) for c in NGSIM_COLUMNS}
        rows: dict[str, list[object]] = {k: [] for k in (
            "vehicle_id", "step", "x_m", "y_m", "heading_rad", "speed_mps", "accel_mps2",
            "length_m", "width_m", "lane")}
        locations: set[str] = set()
        offsets: list[int] = []
        for line, record in enumerate(reader, start=2):
            if not record:
                continue
            if len(record) != len(header):
                raise ReplayFormatError(f"{path}: row {line}: {len(record)} columns, header "
                                        f"has {len(header)}")
            v = {c: _number(path, line, c, record[where[c]]) for c in _NEEDED}
            frame = v["Frame_ID"]
            if frame != int(frame) or frame < 0:
                raise ReplayFormatError(f"{path}: row {line}, column Frame_ID: {frame} is not "
                                        "a non-negative integer")
            rows["vehicle_id"].append(str(int(v["Vehicle_ID"])))
            offsets.append(round(v["Global_Time"] - 100.0 * frame))
            rows["step"].append(int(frame))
            rows["x_m"].append(v["Local_X"] * FEET_M)
            rows["y_m"].append(v["Local_Y"] * FEET_M)
            rows["heading_rad"].append(0.0)
            rows["speed_mps"].append(max(v["v_Vel"], 0.0) * FEET_M)
            rows["accel_mps2"].append(v["v_Acc"] * FEET_M)
            rows["length_m"].append(v["v_length"] * FEET_M)
            rows["width_m"].append(v["v_Width"] * FEET_M)
            rows["lane"].append(str(int(v["Lane_ID"])))
            locations.add(record[where["Location"]].strip())
    if not rows["step"]:
        raise ReplayFormatError(f"{path}: no data rows after the header")
    group = {o: k for k, o in enumerate(sorted(set(offsets)))}
    rows["vehicle_id"] = [vid if group[o] == 0 else f"{vid}#{group[o]}"
                          for vid, o in zip(rows["vehicle_id"], offsets, strict=True)]
    where_name = "/".join(sorted(locations))
    kind = scenario_type or (f"freeway ({where_name})" if where_name.lower() in ("us-101", "i-80")
                             else f"urban arterial ({where_name})")
    table = sorted_table(rows, dt_s=NGSIM_DT_S, source=str(path), scenario_type=kind)
    return _with_heading(table)


def _with_heading(t: Trajectories) -> Trajectories:
    """Heading from each vehicle's motion between its consecutive states."""
    heading = np.full(t.n_rows, math.pi / 2.0)  # +Local_Y
    ids = np.asarray(t.vehicle_id)
    order = np.lexsort((t.step, ids))  # by vehicle, then step
    same = ids[order][1:] == ids[order][:-1]
    dx, dy = np.diff(t.x_m[order]), np.diff(t.y_m[order])
    moved = same & (np.hypot(dx, dy) > 0.05)
    later = order[1:][moved]
    heading[later] = np.arctan2(dy[moved], dx[moved])
    return replace(t, heading_rad=heading)

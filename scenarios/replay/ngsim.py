"""Raw NGSIM trajectory CSV (the 25-column US DOT / data.gov schema) to :class:`Trajectories`.

Local_X (lateral), Local_Y (along the road), v_length, v_Width are feet; v_Vel ft/s, v_Acc
ft/s^2; converted to SI (``units`` overrides them for exports in other units, e.g. ``{"length":
"m", "speed": "m/s", "accel": "m/s2"}``). Local_X/Local_Y are the *front centre* of the vehicle
(NGSIM data dictionary); the table holds rectangle centres, so half a length is taken off along
the heading. Time comes from Frame_ID (0.1 s steps; Global_Time is not a usable epoch in the
public exports). Rows may come in any order. NGSIM gives no heading: it is taken from each
vehicle's successive positions (the road direction, +Local_Y, for a vehicle's first state or
while it stands). Preceding gives the recorded leader (0 = none); Lane_ID the lane.

Some exports concatenate two recording periods that share one Frame_ID numbering (the
Peachtree sample does: its rows have two values of ``Global_Time - 100 ms * Frame_ID``, and
vehicles of the two overlap physically at equal frames, never interact through Preceding,
and reuse Vehicle_IDs). Each such offset is its own *segment*: its vehicles never share a
scene with the other segment's, and a vehicle of the k-th segment (k > 0, by increasing
offset) gets the id ``"<Vehicle_ID>#k"`` so that two vehicles never share one.
"""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from scenarios.replay.table import (
    ReplayFormatError,
    Trajectories,
    check_plausible,
    check_speed_units,
    csv_header,
    csv_records,
    sorted_table,
    unit_factors,
    vehicle_order,
)

FEET_M = 0.3048
NGSIM_DT_S = 0.1
NGSIM_COLUMNS: tuple[str, ...] = (
    "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y", "Global_X",
    "Global_Y", "v_length", "v_Width", "v_Class", "v_Vel", "v_Acc", "Lane_ID", "O_Zone",
    "D_Zone", "Int_ID", "Section_ID", "Direction", "Movement", "Preceding", "Following",
    "Space_Headway", "Time_Headway", "Location")
_NEEDED = ("Vehicle_ID", "Frame_ID", "Global_Time", "Local_X", "Local_Y", "v_length", "v_Width",
           "v_Vel", "v_Acc", "Lane_ID", "Preceding")
#: Largest plausible v_Vel [ft/s] (about 136 km/h): NGSIM's sites are urban streets and
#: freeways; above it the column is not ft/s.
MAX_SPEED_FPS = 125.0
#: Largest plausible v_length [ft]: NGSIM's longest trucks are about 76 ft.
MAX_LENGTH_FT = 90.0
#: The units of the NGSIM data dictionary.
NGSIM_UNITS = {"length": "ft", "speed": "ft/s", "accel": "ft/s2"}
_PLAUSIBLE_COLUMNS = {"length_m": "v_length", "width_m": "v_Width", "speed_mps": "v_Vel",
                      "accel_mps2": "v_Acc"}


def _number(path: Path, line: int, column: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ReplayFormatError(f"{path}: row {line}, column {column}: {text!r} is not a "
                                "number") from None
    if not math.isfinite(value):
        raise ReplayFormatError(f"{path}: row {line}, column {column}: {text!r} is not finite")
    return value


def _integer(path: Path, line: int, column: str, value: float) -> int:
    if value != int(value) or value < 0:
        raise ReplayFormatError(f"{path}: row {line}, column {column}: {value:g} is not a "
                                "non-negative integer")
    return int(value)


def load_ngsim_csv(path: Path | str, scenario_type: str = "",
                   units: dict[str, str] | None = None) -> Trajectories:
    """Read one NGSIM CSV; ``scenario_type`` defaults to "urban arterial (<Location>)" or
    "freeway (<Location>)" for us-101 / i-80; ``units`` (quantity -> unit, see
    :data:`scenarios.replay.table.UNITS`) for a file not in NGSIM's feet."""
    path = Path(path)
    unit, factor = unit_factors(NGSIM_UNITS, units)
    to_m, to_mps, to_mps2 = factor["length"], factor["speed"], factor["accel"]
    with path.open(newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh)
        header = csv_header(path, reader)
        if header is None:
            raise ReplayFormatError(f"{path}: row 1: empty file, expected the NGSIM header")
        missing = [c for c in NGSIM_COLUMNS if c not in header]
        if missing:
            raise ReplayFormatError(f"{path}: row 1 (header): missing column(s) {missing}")
        where = {c: header.index(c) for c in NGSIM_COLUMNS}
        rows: dict[str, list[object]] = {k: [] for k in (
            "vehicle_id", "step", "x_m", "y_m", "heading_rad", "speed_mps", "accel_mps2",
            "length_m", "width_m", "lane", "leader_id", "source_row", "segment")}
        locations: set[str] = set()
        offsets: list[int] = []
        dropped: dict[str, int] = {}
        for line, record in csv_records(path, reader, len(header), dropped):
            v = {c: _number(path, line, c, record[where[c]]) for c in _NEEDED}
            frame = _integer(path, line, "Frame_ID", v["Frame_ID"])
            vid = _integer(path, line, "Vehicle_ID", v["Vehicle_ID"])
            rows["vehicle_id"].append(str(vid))
            offsets.append(round(v["Global_Time"] - 100.0 * frame))
            rows["step"].append(frame)
            rows["x_m"].append(v["Local_X"] * to_m)
            rows["y_m"].append(v["Local_Y"] * to_m)
            rows["heading_rad"].append(0.0)
            rows["speed_mps"].append(v["v_Vel"] * to_mps)
            rows["accel_mps2"].append(v["v_Acc"] * to_mps2)
            rows["length_m"].append(v["v_length"] * to_m)
            rows["width_m"].append(v["v_Width"] * to_m)
            rows["lane"].append(str(_integer(path, line, "Lane_ID", v["Lane_ID"])))
            rows["leader_id"].append(_integer(path, line, "Preceding", v["Preceding"]))
            rows["source_row"].append(line)
            locations.add(record[where["Location"]].strip())
    if not rows["step"]:
        raise ReplayFormatError(f"{path}: no data rows after the header")
    group = {o: k for k, o in enumerate(sorted(set(offsets)))}
    rows["segment"] = [group[o] for o in offsets]

    def named(vid: object, o: int) -> str:
        return str(vid) if group[o] == 0 else f"{vid}#{group[o]}"

    rows["vehicle_id"] = [named(vid, o) for vid, o in zip(rows["vehicle_id"], offsets,
                                                          strict=True)]
    rows["leader_id"] = ["" if lead == 0 else named(lead, o)
                         for lead, o in zip(rows["leader_id"], offsets, strict=True)]
    where_name = "/".join(sorted(locations))
    kind = scenario_type or (f"freeway ({where_name})" if where_name.lower() in ("us-101", "i-80")
                             else f"urban arterial ({where_name})")
    table = sorted_table(rows, dt_s=NGSIM_DT_S, source=str(path), scenario_type=kind,
                         dropped=dropped, id_column="Vehicle_ID", step_column="Frame_ID")
    check_plausible(table, _PLAUSIBLE_COLUMNS, unit,
                    {"speed_mps": (0.0, MAX_SPEED_FPS * FEET_M),
                     "length_m": (0.0, MAX_LENGTH_FT * FEET_M)})
    check_speed_units(table, "v_Vel", unit["speed"])
    return _front_to_centre(_with_heading(table))


def _with_heading(t: Trajectories) -> Trajectories:
    """Heading from each vehicle's motion between its consecutive states (the previous
    heading while it stands still)."""
    heading = np.full(t.n_rows, math.pi / 2.0)  # +Local_Y
    order = vehicle_order(t)
    ids = np.asarray(t.vehicle_id)[order]
    same = ids[1:] == ids[:-1]
    dx, dy = np.diff(t.x_m[order]), np.diff(t.y_m[order])
    moved = same & (np.hypot(dx, dy) > 0.05)
    direction = np.where(moved, np.arctan2(dy, dx), np.nan)
    current = math.pi / 2.0
    for k in range(order.size):  # carry the last motion's direction through standstill
        if k == 0 or not same[k - 1]:
            # a vehicle's first state: the direction of its first motion, if any
            nxt = k
            while nxt < same.size and same[nxt] and not moved[nxt]:
                nxt += 1
            current = (float(direction[nxt]) if nxt < same.size and same[nxt] and moved[nxt]
                       else math.pi / 2.0)
        elif moved[k - 1]:
            current = float(direction[k - 1])
        heading[order[k]] = current
    return replace(t, heading_rad=heading)


def _front_to_centre(t: Trajectories) -> Trajectories:
    half = 0.5 * t.length_m
    return replace(t, x_m=t.x_m - half * np.cos(t.heading_rad),
                   y_m=t.y_m - half * np.sin(t.heading_rad))

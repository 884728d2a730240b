"""One table type for recorded trajectories, whatever file they came from, and the checks
every loader shares (duplicates, time order, units)."""

from __future__ import annotations

import csv
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Recorded speed / speed from the displacement between consecutive states: outside this
#: band (median over a vehicle's moving steps) the speed column is not in the unit the
#: format says (ft/s read as m/s gives 0.30, m/s read as ft/s 3.28, km/h read as m/s 3.6).
SPEED_RATIO_BAND = (0.6, 1.6)
#: Displacements below this per step [m] say nothing about the speed unit (standstill noise).
_MOVING_M = 0.2


class ReplayFormatError(ValueError):
    """A malformed recording; the message names the file, the row (or element) and the
    column (or field)."""


#: Longest CSV field accepted [characters] (the csv module's default limit): a longer one is
#: not a number of a trajectory file (a binary file, or an unclosed quote swallowing lines).
MAX_FIELD_CHARS = 131_072


def csv_header(path: object, reader: Iterator[list[str]]) -> list[str] | None:
    """Row 1 of a CSV file (stripped cells; a UTF-8 byte-order mark is dropped by opening
    with ``utf-8-sig``), None when the file is empty; unreadable text is an error naming the
    file and row."""
    try:
        header = next(reader, None)
    except (csv.Error, UnicodeDecodeError) as err:
        raise ReplayFormatError(f"{path}: row 1: {_csv_problem(err)}") from None
    return None if header is None else [h.strip() for h in header]


def _csv_problem(err: Exception) -> str:
    if isinstance(err, UnicodeDecodeError):
        return f"not UTF-8 text (byte {err.start} of the read block: {err.reason})"
    text = str(err)
    if "field larger than field limit" in text:
        return (f"a field longer than {MAX_FIELD_CHARS} characters (not a trajectory file, or "
                "an unclosed quote)")
    return f"not readable as CSV ({text})"


def csv_records(path: object, reader: Iterable[list[str]], n_columns: int,
                dropped: dict[str, int]) -> Iterator[tuple[int, list[str]]]:
    """``(row number, record)`` of a CSV body after its header (row 1): blank lines are
    counted in ``dropped["blank line"]``, a record whose column count differs from the
    header's is an error naming the row, and so is an oversized field or text that is not
    UTF-8."""
    records = iter(reader)
    line = 1
    while True:
        line += 1
        try:
            record = next(records)
        except StopIteration:
            return
        except (csv.Error, UnicodeDecodeError) as err:
            raise ReplayFormatError(f"{path}: row {line}: {_csv_problem(err)}") from None
        if not record or not any(cell.strip() for cell in record):
            dropped["blank line"] = dropped.get("blank line", 0) + 1
            continue
        if len(record) != n_columns:
            raise ReplayFormatError(f"{path}: row {line}: {len(record)} columns, header "
                                    f"has {n_columns}")
        yield line, record


@dataclass(frozen=True)
class Trajectories:
    """Rows = (vehicle, time step) states, sorted by segment, step, then vehicle id. SI units;
    positions are the centre of the vehicle's rectangle in a local Cartesian frame."""

    vehicle_id: tuple[str, ...]
    step: NDArray[np.int64]
    """(S,) time step index (time = step * dt_s)."""
    x_m: FloatArray
    y_m: FloatArray
    heading_rad: FloatArray
    speed_mps: FloatArray
    accel_mps2: FloatArray
    length_m: FloatArray
    width_m: FloatArray
    lane: tuple[str, ...]
    """(S,) lane (lanelet id, NGSIM Lane_ID); "" where unknown."""
    dt_s: float
    source: str
    """The file it was read from."""
    scenario_type: str
    """What kind of road (e.g. "highway", "urban intersection"), from the file's tags."""
    tags: tuple[str, ...] = field(default_factory=tuple)
    segment: NDArray[np.int64] | None = None
    """(S,) recording segment: states of different segments were never on the road together
    (NGSIM exports that concatenate two recording periods with one frame numbering); None
    means one segment."""
    leader_id: tuple[str, ...] | None = None
    """(S,) the recorded leader's vehicle id ("" none), where the format records it (NGSIM
    Preceding); None: leaders are found geometrically."""
    source_row: NDArray[np.int64] | None = None
    """(S,) line (or state index) in the file that gave each row, for messages."""
    dropped: Mapping[str, int] = field(default_factory=dict)
    """What the loader skipped, by reason, with counts (nothing is dropped silently)."""

    def __post_init__(self) -> None:
        n = len(self.vehicle_id)
        for name in ("step", "x_m", "y_m", "heading_rad", "speed_mps", "accel_mps2", "length_m",
                     "width_m"):
            if np.shape(getattr(self, name)) != (n,):
                raise ValueError(f"Trajectories.{name} must have shape ({n},), got "
                                 f"{np.shape(getattr(self, name))}")
        for name in ("lane", "leader_id"):
            value = getattr(self, name)
            if value is not None and len(value) != n:
                raise ValueError(f"Trajectories.{name} must have {n} entries, got {len(value)}")
        for name in ("segment", "source_row"):
            value = getattr(self, name)
            if value is not None and np.shape(value) != (n,):
                raise ValueError(f"Trajectories.{name} must have shape ({n},)")

    @property
    def n_rows(self) -> int:
        return len(self.vehicle_id)

    @property
    def n_vehicles(self) -> int:
        return len(set(self.vehicle_id))

    @property
    def time_s(self) -> FloatArray:
        return np.asarray(self.step * self.dt_s, dtype=float)

    @property
    def segments(self) -> NDArray[np.int64]:
        """(S,) segment of every row (zeros when the table has one)."""
        return (np.zeros(self.n_rows, dtype=np.int64) if self.segment is None
                else self.segment)

    def steps(self) -> NDArray[np.int64]:
        """The distinct time steps, ascending (of every segment together)."""
        return np.unique(self.step)

    def rows_at(self, step: int, segment: int = 0) -> NDArray[np.int64]:
        """Row indices of the given step of ``segment`` (sorted by vehicle id)."""
        seg = self.segments
        key = seg * (int(self.step.max()) + 2) + self.step
        target = segment * (int(self.step.max()) + 2) + step
        lo, hi = np.searchsorted(key, [target, target + 1])
        return np.arange(lo, hi, dtype=np.int64)

    def row_name(self, row: int) -> str:
        """"row 17" (the file's line / state) for messages."""
        if self.source_row is None:
            return f"state {row}"
        return f"row {int(self.source_row[row])}"


def sorted_table(rows: dict[str, list[object]], *, dt_s: float, source: str,
                 scenario_type: str, tags: tuple[str, ...] = (),
                 dropped: Mapping[str, int] | None = None,
                 id_column: str = "vehicle_id", step_column: str = "step") -> Trajectories:
    """Build a :class:`Trajectories` from column lists in any row order. Optional columns:
    ``segment``, ``leader_id``, ``source_row``. A (segment, vehicle, step) given twice raises
    :class:`ReplayFormatError` naming both rows and the id/step columns."""
    ids = [str(v) for v in rows["vehicle_id"]]
    n = len(ids)
    step = np.asarray(rows["step"], dtype=np.int64)
    segment = np.asarray(rows.get("segment", [0] * n), dtype=np.int64)
    line = np.asarray(rows.get("source_row", list(range(n))), dtype=np.int64)
    order = np.lexsort((np.asarray(ids), step, segment))
    for a, b in pairwise(order.tolist()):
        if (segment[a], step[a], ids[a]) == (segment[b], step[b], ids[b]):
            first, second = sorted((int(line[a]), int(line[b])))
            raise ReplayFormatError(
                f"{source}: row {second}, columns {id_column}/{step_column}: duplicate state "
                f"(row {first} is the same state): vehicle {ids[a]} has two states at step "
                f"{step[a]}")

    def col(name: str) -> FloatArray:
        return np.asarray(rows[name], dtype=float)[order]

    leader = rows.get("leader_id")
    return Trajectories(
        vehicle_id=tuple(ids[i] for i in order), step=step[order], x_m=col("x_m"),
        y_m=col("y_m"), heading_rad=col("heading_rad"), speed_mps=col("speed_mps"),
        accel_mps2=col("accel_mps2"), length_m=col("length_m"), width_m=col("width_m"),
        lane=tuple(str(rows["lane"][i]) for i in order), dt_s=dt_s, source=source,
        scenario_type=scenario_type, tags=tags,
        segment=segment[order] if "segment" in rows else None,
        leader_id=None if leader is None else tuple(str(leader[i]) for i in order),
        source_row=line[order], dropped=dict(dropped or {}))


def vehicle_order(t: Trajectories) -> NDArray[np.int64]:
    """Row indices sorted by (segment, vehicle, step): each vehicle's states in time order."""
    return np.lexsort((t.step, np.asarray(t.vehicle_id), t.segments))


def check_speed_units(t: Trajectories, column: str, unit: str) -> None:
    """Raise :class:`ReplayFormatError` when the recorded speeds disagree with the motion.

    The median ratio, over all moving steps (consecutive states 1 step apart), of the recorded
    speed to the speed from the displacement must lie in :data:`SPEED_RATIO_BAND` (a unit
    error scales the whole column; single noisy vehicles do not count); the message names the
    file, the first moving row and ``column``.
    """
    order = vehicle_order(t)
    ids = np.asarray(t.vehicle_id)[order]
    same = (ids[1:] == ids[:-1]) & (np.diff(t.step[order]) == 1)
    dist = np.hypot(np.diff(t.x_m[order]), np.diff(t.y_m[order]))
    moving = same & (dist > _MOVING_M)
    if moving.sum() < 3:
        return  # too little motion to judge
    ratio = t.speed_mps[order][1:][moving] / (dist[moving] / t.dt_s)
    med = float(np.median(ratio))
    lo, hi = SPEED_RATIO_BAND
    if not lo <= med <= hi:
        row = int(order[1:][moving].min())
        raise ReplayFormatError(
            f"{t.source}: {t.row_name(row)}, column {column}: the recorded speeds are {med:.2f} "
            f"times the speed of the motion (median over {int(moving.sum())} moving steps); "
            f"expected {unit} (wrong units?)")


def check_time_order(source: str, what: str, lines: list[int], times: list[float],
                     column: str) -> None:
    """States of one vehicle given in file order must have strictly increasing time."""
    for k in range(1, len(times)):
        if times[k] == times[k - 1]:
            raise ReplayFormatError(
                f"{source}: row {lines[k]}, column {column}: duplicate state: {what} has time "
                f"{times[k]:g} twice (row {lines[k - 1]})")
        if times[k] < times[k - 1]:
            raise ReplayFormatError(
                f"{source}: row {lines[k]}, column {column}: {what}'s time {times[k]:g} does "
                f"not increase (row {lines[k - 1]} has {times[k - 1]:g}): non-monotone time")


# ------------------------------------------------------------------ units and plausibility
#: Units a file may give each quantity in (``--units``), with their factor to SI.
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "ft": 0.3048, "cm": 0.01, "km": 1000.0},
    "speed": {"m/s": 1.0, "ft/s": 0.3048, "km/h": 1.0 / 3.6, "mph": 0.44704},
    "accel": {"m/s2": 1.0, "ft/s2": 0.3048},
}
#: Plausible magnitudes of a road vehicle's recorded state (SI, both ends included except a
#: size of 0): outside them the file is broken or not in the units it is read in.
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "length_m": (0.0, 30.0), "width_m": (0.0, 5.0), "speed_mps": (0.0, 70.0),
    "accel_mps2": (-15.0, 15.0),
}
_QUANTITY_OF = {"length_m": "length", "width_m": "length", "speed_mps": "speed",
                "accel_mps2": "accel"}
_WHAT = {"length_m": "vehicle length", "width_m": "vehicle width", "speed_mps": "speed",
         "accel_mps2": "acceleration"}


def parse_units(text: str) -> dict[str, str]:
    """``"length=m,speed=km/h"`` -> ``{"length": "m", "speed": "km/h"}``; a quantity or unit
    not in :data:`UNITS` is a ``ValueError`` listing the valid ones."""
    out: dict[str, str] = {}
    for item in (p.strip() for p in text.split(",") if p.strip()):
        quantity, sep, unit = (s.strip() for s in item.partition("="))
        if not sep or quantity not in UNITS:
            raise ValueError(f"--units {text!r}: {item!r} is not QUANTITY=UNIT with QUANTITY one "
                             f"of {sorted(UNITS)}")
        if unit not in UNITS[quantity]:
            raise ValueError(f"--units {text!r}: unit {unit!r} of {quantity} is not one of "
                             f"{list(UNITS[quantity])}")
        out[quantity] = unit
    return out


def unit_factors(defaults: Mapping[str, str], units: Mapping[str, str] | None
                 ) -> tuple[dict[str, str], dict[str, float]]:
    """(unit, factor to SI) of each quantity: the format's ``defaults`` with ``units`` over
    them."""
    for quantity in dict(units or {}):
        if quantity not in defaults:
            raise ValueError(f"--units {quantity}=...: the format has no {quantity} to give in "
                             f"other units (its quantities: {', '.join(defaults)})")
    names = {**defaults, **dict(units or {})}
    for quantity, unit in names.items():
        if unit not in UNITS.get(quantity, {}):
            raise ValueError(f"unit {unit!r} of {quantity} is not one of "
                             f"{list(UNITS.get(quantity, {}))}")
    return names, {q: UNITS[q][u] for q, u in names.items()}


def check_plausible(t: Trajectories, columns: Mapping[str, str], units: Mapping[str, str],
                    limits: Mapping[str, tuple[float, float]] | None = None) -> None:
    """Every length, width, speed and acceleration of ``t`` (the fields named in ``columns``,
    field -> the file's column) within :data:`PLAUSIBLE` (``limits`` override it per field);
    else :class:`ReplayFormatError` naming the file, the first row (in file order), the column
    and the value in the file's unit."""
    bounds = {**PLAUSIBLE, **dict(limits or {})}
    for field_name, column in columns.items():
        values = np.asarray(getattr(t, field_name), dtype=float)
        lo, hi = bounds[field_name]
        size = field_name in ("length_m", "width_m")
        bad = ~((values > lo) if size else (values >= lo)) | (values > hi)
        if not bad.any():
            continue
        rows = np.flatnonzero(bad)
        order = t.source_row[rows] if t.source_row is not None else rows
        row = int(rows[np.argmin(order)])
        quantity = _QUANTITY_OF[field_name]
        unit = units[quantity]
        factor = UNITS[quantity][unit]
        raise ReplayFormatError(
            f"{t.source}: {t.row_name(row)}, column {column}: {values[row] / factor:g} {unit} "
            f"is not a plausible {_WHAT[field_name]} ({lo / factor:g} to {hi / factor:g} "
            f"{unit}); wrong units? (--units {quantity}=UNIT, UNIT one of "
            f"{', '.join(UNITS[quantity])})")

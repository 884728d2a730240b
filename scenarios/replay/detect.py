"""Which format a recording is in, and one call that loads any of them."""

from __future__ import annotations

import csv
from importlib import resources
from pathlib import Path

from scenarios.replay.commonroad import load_commonroad
from scenarios.replay.interaction import (
    INTERACTION_COLUMNS,
    load_interaction_csv,
    load_lanelet2_osm,
)
from scenarios.replay.lanemap import LaneMap
from scenarios.replay.ngsim import NGSIM_COLUMNS, load_ngsim_csv
from scenarios.replay.table import ReplayFormatError, Trajectories

FORMATS = ("commonroad", "ngsim", "interaction")


def detect_format(path: Path) -> str:
    """"commonroad" (XML with a <commonRoad> root), "ngsim" or "interaction" (CSV, by the
    header's columns)."""
    with path.open("rb") as fh:
        head = fh.read(4096).decode("utf-8-sig", errors="replace")  # a byte-order mark is fine
    if head.lstrip().startswith("<"):
        if "<commonRoad" in head:
            return "commonroad"
        raise ReplayFormatError(f"{path}: XML without a <commonRoad> root element (a Lanelet2 "
                                ".osm map is given with --map, next to its track CSV)")
    header = {h.strip() for h in next(csv.reader([head.splitlines()[0] if head else ""]))}
    if set(NGSIM_COLUMNS) <= header:
        return "ngsim"
    if set(INTERACTION_COLUMNS) <= header:
        return "interaction"
    raise ReplayFormatError(
        f"{path}: row 1 (header): neither the NGSIM columns {list(NGSIM_COLUMNS)} nor the "
        f"INTERACTION columns {list(INTERACTION_COLUMNS)}")


def load_recording(path: Path | str, map_path: Path | str | None = None,
                   units: dict[str, str] | None = None
                   ) -> tuple[Trajectories, LaneMap | None, str]:
    """(table, lane map or None, format) of any supported recording; an INTERACTION track
    file takes its Lanelet2 map from ``map_path``; ``units`` (quantity -> unit,
    :data:`scenarios.replay.table.UNITS`) for a file whose units differ from its format's."""
    path = Path(path)
    if not path.is_file():
        raise ReplayFormatError(f"{path}: no such file")
    kind = detect_format(path)
    if kind == "commonroad":
        if map_path is not None:
            raise ReplayFormatError(f"{path}: a CommonRoad file carries its own lanelet map; "
                                    "--map applies to INTERACTION track files")
        table, lane_map = load_commonroad(path, units)
        return table, lane_map, kind
    if kind == "ngsim":
        if map_path is not None:
            raise ReplayFormatError(f"{path}: NGSIM CSV lanes come from Lane_ID; --map applies "
                                    "to INTERACTION track files")
        return load_ngsim_csv(path, units=units), None, kind
    if map_path is not None and not Path(map_path).is_file():
        raise ReplayFormatError(f"{map_path}: no such map file")
    osm = load_lanelet2_osm(map_path) if map_path is not None else None
    return load_interaction_csv(path, osm, units=units), osm, kind


def shipped_data() -> Path:
    """The folder of the recordings shipped with the package (``scenarios/replay/data``)."""
    return Path(str(resources.files("scenarios.replay").joinpath("data")))

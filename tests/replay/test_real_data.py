"""Loaders on every real file of the shared data folder and on the shipped copies, against
values computed here independently (csv / ElementTree counts, a speed converted by hand)."""

from __future__ import annotations

import csv
import hashlib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from scenarios.replay import (
    load_commonroad,
    load_interaction_csv,
    load_lanelet2_osm,
    load_ngsim_csv,
    replay_scenes,
    shipped_data,
)
from scenarios.replay.interaction import utm_xy

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
needs_shared = pytest.mark.skipif(not SHARED.is_dir(),
                                  reason=f"shared data folder {SHARED} not present")
SHIPPED = shipped_data()
PEACH_CSV = "ngsim_peachtree_first5000rows.csv"


def xml_counts(path: Path) -> tuple[int, int]:
    """(vehicles, states incl. initial) by ElementTree, both CommonRoad versions."""
    root = ET.parse(path).getroot()
    obs = root.findall("dynamicObstacle") + [o for o in root.findall("obstacle")
                                             if (o.findtext("role") or "").strip() == "dynamic"]
    return len(obs), sum(1 + len(o.findall("trajectory/state")) for o in obs)


def csv_counts(path: Path) -> tuple[int, int, int]:
    """(rows, vehicles by (Vehicle_ID, time offset), distinct Vehicle_IDs) of an NGSIM CSV."""
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    keys = {(r["Vehicle_ID"], round(float(r["Global_Time"]) - 100 * int(r["Frame_ID"])))
            for r in rows}
    return len(rows), len(keys), len({r["Vehicle_ID"] for r in rows})


@needs_shared
@pytest.mark.parametrize("name", ["USA_US101-4_1_T-1.xml", "USA_Peach-4_8_T-1.xml",
                                  "USA_Lanker-1_1_T-1.xml"])
def test_every_commonroad_file(name: str) -> None:
    path = SHARED / "commonroad-ngsim" / name
    vehicles, states = xml_counts(path)
    t, lane_map = load_commonroad(path)
    assert (t.n_vehicles, t.n_rows) == (vehicles, states)
    # the shared README's counts: trajectory states plus one initial state per vehicle
    readme = {"USA_US101-4_1_T-1.xml": (22, 1249, 12), "USA_Peach-4_8_T-1.xml": (9, 359, 79),
              "USA_Lanker-1_1_T-1.xml": (24, 914, 91)}[name]
    assert (vehicles, states - vehicles, len(lane_map.lanelets)) == readme
    root = ET.parse(path).getroot()
    obs = (root.findall("dynamicObstacle") or root.findall("obstacle"))[0]
    first = float(obs.findtext("initialState/velocity/exact") or "nan")
    row = t.vehicle_id.index(str(obs.get("id")))  # its first row is its earliest state
    assert t.speed_mps[row] == pytest.approx(max(first, 0.0))
    assert np.isfinite(t.speed_mps).all() and t.speed_mps.max() < 25.0
    assert t.dropped == {}
    assert sum(1 for x in t.lane if x) > 0.95 * t.n_rows  # states on a lanelet
    scenes = list(replay_scenes(t, lane_map))
    assert len(scenes) == len(np.unique(t.step))
    assert sum(s.pairs.shape[0] for s in scenes) > 0


@needs_shared
def test_ngsim_peachtree_sample() -> None:
    path = SHARED / "ngsim-peachtree-sample" / PEACH_CSV
    rows, vehicles, ids = csv_counts(path)
    assert (rows, ids) == (5000, 162)  # the shared README's counts
    t = load_ngsim_csv(path)
    assert (t.n_rows, t.n_vehicles) == (rows, vehicles)
    assert t.step.min() == 45 and t.step.max() == 8736
    assert int(t.segments.max()) == 1  # two recording periods (docs/replay.md)
    # the file's first data row: vehicle 352, frame 3380, v_Vel 33.96 ft/s = 10.351008 m/s;
    # its Global_Time offset (1163368300 - 100 * 3380) is the second one: id "352#1"
    k = next(i for i in range(t.n_rows) if t.vehicle_id[i] == "352#1" and t.step[i] == 3380)
    assert t.speed_mps[k] == pytest.approx(10.351008)
    assert t.length_m[k] == pytest.approx(4.572)  # 15 ft
    for scene in replay_scenes(t):  # no two vehicles of one scene overlap
        if len(scene.ids) > 1:
            d = np.hypot(*(scene.centre_m[:, None, :] - scene.centre_m[None, :, :]).T)
            np.fill_diagonal(d, np.inf)
            assert d.min() > 1.0, (scene.segment, scene.step, scene.ids)


@needs_shared
def test_interaction_fixture() -> None:
    folder = SHARED / "interaction-format-fixture"
    lane_map = load_lanelet2_osm(folder / "TestScenarioForScripts.osm")
    assert sorted(ll.id for ll in lane_map.lanelets) == ["20", "21"]
    l20 = lane_map.by_id["20"]
    # node 1 (lat 9.03483e-6, lon 8.97435e-6) is (1, 1) m and node 2 (101, 1) m from the
    # origin: the fixture's tracks run from x = 1 to 100 at y = 2.5 and 5.5
    np.testing.assert_allclose(l20.right_m, [[1.0, 1.0], [101.0, 1.0]], atol=0.01)
    np.testing.assert_allclose(lane_map.by_id["21"].left_m[0], [101.0, 4.0], atol=0.01)
    with (folder / "vehicle_tracks_000.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    t = load_interaction_csv(folder / "vehicle_tracks_000.csv", lane_map)
    assert (t.n_rows, t.n_vehicles) == (len(rows), len({r["track_id"] for r in rows})) == (170, 2)
    np.testing.assert_allclose(t.speed_mps, 10.0)  # vx = 10, vy = 0
    track2 = np.asarray(t.vehicle_id) == "2"
    inside = (t.x_m[track2] > 3.0) & (t.x_m[track2] < 99.0)
    assert {t.lane[i] for i in np.flatnonzero(track2)[inside]} == {"21"}


def test_utm_projection_known_points() -> None:
    xy = utm_xy(np.array([0.0, 0.0]), np.array([3.0, 0.0]), zone=31)
    np.testing.assert_allclose(xy[0], [500000.0, 0.0], atol=1e-6)  # the central meridian
    np.testing.assert_allclose(xy[1], [166021.443, 0.0], atol=0.01)  # (0 N, 0 E) in 31N


def test_shipped_copies_match_their_sources() -> None:
    # byte-for-byte copies: the sha256 prefixes of the shared README
    for rel, prefix in (("commonroad/USA_Peach-4_8_T-1.xml", "87458d49"),):
        assert hashlib.sha256((SHIPPED / rel).read_bytes()).hexdigest().startswith(prefix)
    for licence in ("commonroad/LICENSE.commonroad-io.txt",
                    "interaction/LICENSE.interaction-dataset-scripts.txt", "README.md"):
        assert (SHIPPED / licence).stat().st_size > 500


@needs_shared
def test_shipped_ngsim_excerpt_is_verbatim_rows_of_the_sample() -> None:
    sample = (SHARED / "ngsim-peachtree-sample" / PEACH_CSV).read_text().splitlines()
    excerpt = (SHIPPED / "ngsim" / "ngsim_peachtree_excerpt.csv").read_text().splitlines()
    assert excerpt[0] == sample[0]
    lines = set(sample[1:])
    assert all(line in lines for line in excerpt[1:])
    assert len(excerpt) - 1 == 1011


def test_shipped_ngsim_excerpt_loads() -> None:
    path = SHIPPED / "ngsim" / "ngsim_peachtree_excerpt.csv"
    rows, vehicles, _ = csv_counts(path)
    t = load_ngsim_csv(path)
    assert (t.n_rows, t.n_vehicles) == (rows, vehicles) == (1011, 9)
    assert sum(s.pairs.shape[0] for s in replay_scenes(t)) > 100

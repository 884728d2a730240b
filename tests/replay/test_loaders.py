"""Replay loaders: NGSIM CSV and CommonRoad XML to one table; clear errors; real samples."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scenarios.replay import (
    NGSIM_COLUMNS,
    ReplayFormatError,
    load_commonroad,
    load_ngsim_csv,
    replay_scenes,
)

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
FT = 0.3048


def ngsim_row(vid: int, frame: int, x_ft: float, y_ft: float, vel_fps: float,
              acc: float = 0.0, lane: int = 1) -> list[str]:
    values = dict.fromkeys(NGSIM_COLUMNS, "0")
    values.update(Vehicle_ID=str(vid), Frame_ID=str(frame), Global_Time=str(1000 + 100 * frame),
                  Local_X=str(x_ft), Local_Y=str(y_ft), v_length="15.0", v_Width="6.0",
                  v_Vel=str(vel_fps), v_Acc=str(acc), Lane_ID=str(lane), Location="us-101")
    return [values[c] for c in NGSIM_COLUMNS]


def write_csv(path: Path, rows: list[list[str]]) -> Path:
    path.write_text("\n".join(",".join(r) for r in [list(NGSIM_COLUMNS), *rows]) + "\n")
    return path


def test_ngsim_units_time_and_order(tmp_path: Path) -> None:
    rows = [ngsim_row(2, 11, 6.0, 110.0, 30.0), ngsim_row(1, 11, 6.0, 50.0, 40.0, 2.0),
            ngsim_row(2, 10, 6.0, 107.0, 30.0), ngsim_row(1, 10, 6.0, 46.0, 40.0, 2.0)]
    t = load_ngsim_csv(write_csv(tmp_path / "a.csv", rows))
    assert t.vehicle_id == ("1", "2", "1", "2")
    np.testing.assert_allclose(t.time_s, [1.0, 1.0, 1.1, 1.1])
    np.testing.assert_allclose(t.y_m, np.array([46.0, 107.0, 50.0, 110.0]) * FT)
    np.testing.assert_allclose(t.speed_mps, np.array([40.0, 30.0, 40.0, 30.0]) * FT)
    np.testing.assert_allclose(t.accel_mps2[0], 2.0 * FT)
    np.testing.assert_allclose(t.length_m, 15.0 * FT)
    np.testing.assert_allclose(t.heading_rad, np.pi / 2)  # moving along +Local_Y
    assert t.scenario_type == "freeway (us-101)"
    scenes = list(replay_scenes(t))
    assert [s.step for s in scenes] == [10, 11]
    np.testing.assert_array_equal(scenes[0].pairs, [[0, 1]])  # 1 follows 2
    assert scenes[0].gap_m[0] == pytest.approx((107.0 - 46.0 - 15.0) * FT)


@pytest.mark.parametrize(("mutate", "message"), [
    (lambda r: r.__setitem__(NGSIM_COLUMNS.index("v_Vel"), "fast"),
     "row 3, column v_Vel: 'fast' is not a number"),
    (lambda r: r.__setitem__(NGSIM_COLUMNS.index("Frame_ID"), "1.5"),
     "row 3, column Frame_ID"),
    (lambda r: r.pop(), "row 3: 24 columns, header has 25"),
    (lambda r: r.__setitem__(NGSIM_COLUMNS.index("Local_Y"), "nan"), "column Local_Y"),
])
def test_ngsim_errors_name_file_row_and_column(tmp_path: Path, mutate, message: str) -> None:
    bad = ngsim_row(1, 2, 0.0, 0.0, 1.0)
    mutate(bad)
    path = write_csv(tmp_path / "bad.csv", [ngsim_row(1, 1, 0.0, 0.0, 1.0), bad])
    with pytest.raises(ReplayFormatError, match=r"bad\.csv") as err:
        load_ngsim_csv(path)
    assert message in str(err.value)


def test_ngsim_missing_column_and_duplicate_state(tmp_path: Path) -> None:
    path = tmp_path / "h.csv"
    path.write_text("Vehicle_ID,Frame_ID\n1,2\n")
    with pytest.raises(ReplayFormatError, match=r"h.csv: row 1 \(header\): missing column"):
        load_ngsim_csv(path)
    dup = write_csv(tmp_path / "d.csv", [ngsim_row(1, 1, 0.0, 0.0, 1.0)] * 2)
    with pytest.raises(ReplayFormatError, match="vehicle 1 has two states at step 1"):
        load_ngsim_csv(dup)


XML = """<?xml version="1.0"?>
<commonRoad benchmarkID="USA_US101-1_1_T-1" timeStepSize="0.1">
 <scenarioTags><highway/></scenarioTags>
 <lanelet id="7">
  <leftBound><point><x>0</x><y>2</y></point><point><x>100</x><y>2</y></point></leftBound>
  <rightBound><point><x>0</x><y>-2</y></point><point><x>100</x><y>-2</y></point></rightBound>
 </lanelet>
 {obstacles}
</commonRoad>"""
OBSTACLE = """<dynamicObstacle id="{id}"><type>car</type>
 <shape><rectangle><length>4</length><width>2</width></rectangle></shape>
 <initialState><position><point><x>{x}</x><y>0</y></point></position>
  <orientation><exact>0</exact></orientation><time><exact>0</exact></time>
  <velocity><exact>{v}</exact></velocity><acceleration><exact>0</exact></acceleration>
 </initialState>
 <trajectory><state><position><point><x>{x1}</x><y>0</y></point></position>
  <orientation><exact>0</exact></orientation><time><exact>1</exact></time>
  <velocity><exact>{v}</exact></velocity><acceleration><exact>0</exact></acceleration>
 </state></trajectory></dynamicObstacle>"""


def test_commonroad_table_lanes_and_scenes(tmp_path: Path) -> None:
    obstacles = (OBSTACLE.format(id=5, x=30, x1=31, v=10) + OBSTACLE.format(id=3, x=10, x1=12,
                                                                           v=20)
                 + OBSTACLE.format(id=9, x=200, x1=201, v=10))
    path = tmp_path / "s.xml"
    path.write_text(XML.format(obstacles=obstacles))
    t, lanelets = load_commonroad(path)
    assert [ll.id for ll in lanelets] == ["7"]
    assert t.vehicle_id == ("3", "5", "9", "3", "5", "9")
    assert t.lane == ("7", "7", "", "7", "7", "")
    assert t.scenario_type == "highway" and t.dt_s == 0.1
    first = next(iter(replay_scenes(t)))
    np.testing.assert_array_equal(first.pairs, [[0, 1], [1, 2]])
    assert first.gap_m[0] == pytest.approx(30 - 10 - 4)
    np.testing.assert_allclose(first.xy_m[0], [12.0, 0.0])  # front bumper


def test_commonroad_errors(tmp_path: Path) -> None:
    path = tmp_path / "e.xml"
    path.write_text(XML.format(obstacles=OBSTACLE.format(id=4, x="ten", x1=1, v=1)))
    with pytest.raises(ReplayFormatError, match=r"e.xml: obstacle 4 state 0, field "
                                                r"position/point/x: 'ten' is not a number"):
        load_commonroad(path)
    path.write_text("<commonRoad")
    with pytest.raises(ReplayFormatError, match=r"e\.xml: not well-formed XML"):
        load_commonroad(path)


@pytest.mark.skipif(not DATA.is_dir(), reason="shared data not present")
def test_real_samples_load() -> None:
    expected = {"USA_US101-4_1_T-1.xml": (22, 1249, "highway"),
                "USA_Peach-4_8_T-1.xml": (9, 359, "urban intersection"),
                "USA_Lanker-1_1_T-1.xml": (24, 914, "urban intersection")}
    for name, (vehicles, states, kind) in expected.items():
        t, lanelets = load_commonroad(DATA / "commonroad-ngsim" / name)
        assert len(set(t.vehicle_id)) == vehicles
        assert t.n_rows == states + vehicles  # trajectory states plus the initial ones
        assert t.scenario_type == kind and lanelets
        assert np.isfinite(t.speed_mps).all() and t.speed_mps.min() >= 0.0
        assert t.speed_mps.max() < 25.0
    t = load_ngsim_csv(DATA / "ngsim-peachtree-sample" / "ngsim_peachtree_first5000rows.csv")
    assert t.n_rows == 5000 and t.step.min() == 45 and t.step.max() == 8736
    assert len({v.split("#")[0] for v in t.vehicle_id}) == 162
    assert t.speed_mps.max() < 30.0

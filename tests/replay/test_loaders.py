"""Replay loaders on small synthetic files: units, time, order, segments, errors."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from scenarios.replay import (
    INTERACTION_COLUMNS,
    NGSIM_COLUMNS,
    ReplayFormatError,
    detect_format,
    load_commonroad,
    load_interaction_csv,
    load_lanelet2_osm,
    load_ngsim_csv,
    load_recording,
    replay_scenes,
)

FT = 0.3048


def ngsim_row(vid: int, frame: int, x_ft: float, y_ft: float, vel_fps: float,
              acc: float = 0.0, lane: int = 1, preceding: int = 0, offset: int = 1000
              ) -> list[str]:
    values = dict.fromkeys(NGSIM_COLUMNS, "0")
    values.update(Vehicle_ID=str(vid), Frame_ID=str(frame),
                  Global_Time=str(offset + 100 * frame), Local_X=str(x_ft), Local_Y=str(y_ft),
                  v_length="15.0", v_Width="6.0", v_Vel=str(vel_fps), v_Acc=str(acc),
                  Lane_ID=str(lane), Preceding=str(preceding), Location="us-101")
    return [values[c] for c in NGSIM_COLUMNS]


def write_csv(path: Path, rows: list[list[str]], header: tuple[str, ...] = NGSIM_COLUMNS
              ) -> Path:
    path.write_text("\n".join(",".join(r) for r in [list(header), *rows]) + "\n")
    return path


def test_ngsim_units_time_order_and_front_to_centre(tmp_path: Path) -> None:
    # vehicle 1 follows vehicle 2 (Preceding); rows shuffled; 3 ft per 0.1 s = 30 ft/s
    rows = [ngsim_row(2, 11, 6.0, 110.0, 30.0), ngsim_row(1, 11, 6.0, 50.0, 40.0, 2.0,
                                                          preceding=2),
            ngsim_row(2, 10, 6.0, 107.0, 30.0), ngsim_row(1, 10, 6.0, 46.0, 40.0, 2.0,
                                                          preceding=2)]
    t = load_ngsim_csv(write_csv(tmp_path / "a.csv", rows))
    assert t.vehicle_id == ("1", "2", "1", "2") and t.dropped == {}
    np.testing.assert_allclose(t.time_s, [1.0, 1.0, 1.1, 1.1])
    # Local_Y is the front centre: the table's centre is half a length (7.5 ft) behind it
    np.testing.assert_allclose(t.y_m, (np.array([46.0, 107.0, 50.0, 110.0]) - 7.5) * FT)
    np.testing.assert_allclose(t.speed_mps, np.array([40.0, 30.0, 40.0, 30.0]) * FT)
    np.testing.assert_allclose(t.accel_mps2[0], 2.0 * FT)
    np.testing.assert_allclose(t.length_m, 15.0 * FT)
    np.testing.assert_allclose(t.heading_rad, np.pi / 2)  # moving along +Local_Y
    assert t.leader_id == ("2", "", "2", "")
    assert t.scenario_type == "freeway (us-101)"
    scenes = list(replay_scenes(t))
    assert [s.step for s in scenes] == [10, 11]
    np.testing.assert_array_equal(scenes[0].pairs, [[0, 1]])  # 1 follows 2
    assert scenes[0].gap_m[0] == pytest.approx((107.0 - 46.0 - 15.0) * FT)
    np.testing.assert_allclose(scenes[0].xy_m[0], [6.0 * FT, 46.0 * FT])  # front bumper


def test_ngsim_segments_never_share_a_scene(tmp_path: Path) -> None:
    # two recording periods with the same frame numbers: another Global_Time offset
    rows = [ngsim_row(1, 5, 6.0, 50.0, 30.0), ngsim_row(1, 6, 6.0, 53.0, 30.0),
            ngsim_row(1, 5, 6.0, 52.0, 30.0, offset=90_000),
            ngsim_row(1, 6, 6.0, 55.0, 30.0, offset=90_000)]
    t = load_ngsim_csv(write_csv(tmp_path / "s.csv", rows))
    assert sorted(set(t.vehicle_id)) == ["1", "1#1"]
    assert [t.vehicle_id[r] for r in t.rows_at(5, segment=1)] == ["1#1"]
    scenes = list(replay_scenes(t))
    assert [(s.segment, s.step, s.ids) for s in scenes] == [
        (0, 5, ["1"]), (0, 6, ["1"]), (1, 5, ["1#1"]), (1, 6, ["1#1"])]
    assert all(s.pairs.size == 0 for s in scenes)  # 2 ft apart, but never together


def test_ngsim_lanes_give_target_lane_neighbours(tmp_path: Path) -> None:
    # NGSIM lane 1 is the leftmost: vehicle 2 (lane 2) has vehicle 1 on its left, ahead
    rows = [ngsim_row(1, 1, 6.0, 100.0, 30.0, lane=1), ngsim_row(2, 1, 18.0, 60.0, 30.0,
                                                                 lane=2),
            ngsim_row(1, 2, 6.0, 103.0, 30.0, lane=1), ngsim_row(2, 2, 18.0, 63.0, 30.0,
                                                                 lane=2)]
    scene = next(iter(replay_scenes(load_ngsim_csv(write_csv(tmp_path / "l.csv", rows)))))
    np.testing.assert_array_equal(scene.lane_index, [1, 0])  # 0 = rightmost
    ego = np.flatnonzero(scene.lat_pairs[:, 0] == 1)
    assert scene.lat_pairs[ego].tolist() == [[1, 0]]
    assert (scene.lat_side[ego], scene.lat_role[ego]) == (1, 1)
    assert scene.lat_gap_m[ego][0] == pytest.approx((100.0 - 60.0 - 15.0) * FT)
    np.testing.assert_array_equal(scene.lane_change_allowed, [[True, False], [False, True]])


@pytest.mark.parametrize(("mutate", "message"), [
    (lambda r: r.__setitem__(NGSIM_COLUMNS.index("v_Vel"), "fast"),
     "row 3, column v_Vel: 'fast' is not a number"),
    (lambda r: r.__setitem__(NGSIM_COLUMNS.index("Frame_ID"), "1.5"),
     "row 3, column Frame_ID"),
    (lambda r: r.pop(), "row 3: 24 columns, header has 25"),
    (lambda r: r.__setitem__(NGSIM_COLUMNS.index("Local_Y"), "nan"), "column Local_Y"),
    (lambda r: r.__setitem__(NGSIM_COLUMNS.index("v_Vel"), "300"),
     "row 3, column v_Vel: 300 ft/s is not a plausible speed (0 to 125 ft/s)"),
    (lambda r: r.__setitem__(NGSIM_COLUMNS.index("v_length"), "150"),
     "row 3, column v_length: 150 ft is not a plausible vehicle length (0 to 90 ft)"),
])
def test_ngsim_errors_name_file_row_and_column(tmp_path: Path,
                                               mutate: Callable[[list[str]], object],
                                               message: str) -> None:
    bad = ngsim_row(1, 2, 0.0, 0.0, 1.0)
    mutate(bad)
    path = write_csv(tmp_path / "bad.csv", [ngsim_row(1, 1, 0.0, 0.0, 1.0), bad])
    with pytest.raises(ReplayFormatError, match=r"bad\.csv") as err:
        load_ngsim_csv(path)
    assert message in str(err.value)


def test_ngsim_missing_column_duplicate_row_and_wrong_speed_unit(tmp_path: Path) -> None:
    path = tmp_path / "h.csv"
    path.write_text("Vehicle_ID,Frame_ID\n1,2\n")
    with pytest.raises(ReplayFormatError, match=r"h.csv: row 1 \(header\): missing column"):
        load_ngsim_csv(path)
    dup = write_csv(tmp_path / "d.csv", [ngsim_row(1, 1, 0.0, 0.0, 1.0),
                                         ngsim_row(1, 2, 0.0, 0.0, 1.0),
                                         ngsim_row(1, 1, 0.0, 0.0, 1.0)])
    with pytest.raises(ReplayFormatError, match=r"d\.csv: row 4, columns Vehicle_ID/Frame_ID: "
                                                r"duplicate state \(row 2"):
        load_ngsim_csv(dup)
    # positions move 3 ft per frame (30 ft/s) but v_Vel says 9.1 (m/s written as ft/s)
    rows = [ngsim_row(1, f, 6.0, 3.0 * f, 9.144) for f in range(10)]
    with pytest.raises(ReplayFormatError, match=r"u\.csv: row \d+, column v_Vel: the recorded "
                                                r"speeds are 0\.30 times"):
        load_ngsim_csv(write_csv(tmp_path / "u.csv", rows))


def test_ngsim_blank_lines_are_counted(tmp_path: Path) -> None:
    path = write_csv(tmp_path / "b.csv", [ngsim_row(1, 1, 0.0, 0.0, 1.0)])
    path.write_text(path.read_text() + "\n,,,\n")
    assert load_ngsim_csv(path).dropped == {"blank line": 2}


XML = """<?xml version="1.0"?>
<commonRoad benchmarkID="USA_US101-1_1_T-1" timeStepSize="0.1">
 <scenarioTags><highway/></scenarioTags>
 <lanelet id="7">
  <leftBound><point><x>0</x><y>2</y></point><point><x>100</x><y>2</y></point></leftBound>
  <rightBound><point><x>0</x><y>-2</y></point><point><x>100</x><y>-2</y></point></rightBound>
  <adjacentLeft ref="8" drivingDir="same"/>
 </lanelet>
 <lanelet id="8">
  <leftBound><point><x>0</x><y>6</y></point><point><x>100</x><y>6</y></point></leftBound>
  <rightBound><point><x>0</x><y>2</y></point><point><x>100</x><y>2</y></point></rightBound>
  <adjacentRight ref="7" drivingDir="same"/>
 </lanelet>
 {obstacles}
</commonRoad>"""
OBSTACLE = """<dynamicObstacle id="{id}"><type>{kind}</type>
 <shape><rectangle><length>4</length><width>2</width></rectangle></shape>
 <initialState><position><point><x>{x}</x><y>{y}</y></point></position>
  <orientation><exact>0</exact></orientation><time><exact>0</exact></time>
  <velocity><exact>{v}</exact></velocity><acceleration><exact>0</exact></acceleration>
 </initialState>
 <trajectory><state><position><point><x>{x1}</x><y>{y}</y></point></position>
  <orientation><exact>0</exact></orientation><time><exact>{t1}</exact></time>
  <velocity><exact>{v}</exact></velocity><acceleration><exact>0</exact></acceleration>
 </state></trajectory></dynamicObstacle>"""


def obstacle(id: int, x: float, x1: float, v: float, y: float = 0.0, t1: int = 1,
             kind: str = "car") -> str:
    return OBSTACLE.format(id=id, x=x, x1=x1, v=v, y=y, t1=t1, kind=kind)


def test_commonroad_table_lanes_neighbours_and_scenes(tmp_path: Path) -> None:
    obstacles = (obstacle(5, 30, 31, 10) + obstacle(3, 10, 12, 20) + obstacle(9, 200, 201, 10)
                 + obstacle(4, 40, 42, 20, y=4.0) + obstacle(6, 50, 50, 0, kind="pedestrian"))
    path = tmp_path / "s.xml"
    path.write_text(XML.format(obstacles=obstacles))
    t, lane_map = load_commonroad(path)
    assert [ll.id for ll in lane_map.lanelets] == ["7", "8"]
    assert lane_map.lane_index == {"7": 0, "8": 1} and lane_map.zones == []
    assert t.vehicle_id == ("3", "4", "5", "9", "3", "4", "5", "9")
    assert t.lane == ("7", "8", "7", "", "7", "8", "7", "")
    assert t.dropped == {"obstacle of type pedestrian (not a vehicle)": 2}
    assert t.scenario_type == "highway" and t.dt_s == 0.1
    first = next(iter(replay_scenes(t, lane_map)))
    np.testing.assert_array_equal(first.pairs, [[0, 2], [2, 3]])
    assert first.gap_m[0] == pytest.approx(30 - 10 - 4)
    np.testing.assert_allclose(first.xy_m[0], [12.0, 0.0])  # front bumper
    # vehicle 5 (index 2, lane 7, x = 30) has 4 (lane 8, on its left) ahead of it (x = 40)
    mine = first.lat_pairs[:, 0] == 2
    assert first.lat_pairs[mine].tolist() == [[2, 1]]
    assert (first.lat_side[mine][0], first.lat_role[mine][0]) == (1, 1)
    assert first.lat_gap_m[mine][0] == pytest.approx(40 - 30 - 4)
    np.testing.assert_array_equal(first.lane_change_allowed[:3],
                                  [[False, True], [True, False], [False, True]])


def test_map_leaders_stay_in_their_lane(tmp_path: Path) -> None:
    # 11 drives in lane 8 just over the line (y = 2.2, 2.2 m from 5's centre, less than the
    # widths + 0.5 m): geometry alone would make 5 its leader; the map says another lane
    path = tmp_path / "n.xml"
    path.write_text(XML.format(obstacles=obstacle(5, 30, 31, 10) + obstacle(11, 20, 21, 10,
                                                                           y=2.2)))
    t, lane_map = load_commonroad(path)
    assert t.vehicle_id[:2] == ("11", "5") and t.lane[:2] == ("8", "7")
    scene = next(iter(replay_scenes(t, lane_map)))
    assert scene.pairs.size == 0
    assert scene.lat_pairs.tolist() == [[0, 1], [1, 0]]  # 5 is right of 11 and ahead
    assert scene.lat_side.tolist() == [-1, 1] and scene.lat_role.tolist() == [1, -1]
    geometric = next(iter(replay_scenes(t)))  # without the map, lanes unknown
    assert geometric.pairs.tolist() == [[0, 1]]


def test_commonroad_errors(tmp_path: Path) -> None:
    path = tmp_path / "e.xml"
    path.write_text(XML.format(obstacles=obstacle(4, "ten", 1, 1)))  # type: ignore[arg-type]
    with pytest.raises(ReplayFormatError, match=r"e.xml: obstacle 4 state 0, field "
                                                r"position/point/x: 'ten' is not a number"):
        load_commonroad(path)
    path.write_text(XML.format(obstacles=obstacle(4, 0, 1, 10, t1=-1)))
    with pytest.raises(ReplayFormatError, match=r"e\.xml: row 2, column time/exact: obstacle "
                                                r"4's time -1 does not increase"):
        load_commonroad(path)
    path.write_text(XML.format(obstacles=obstacle(4, 0, 1, 10, t1=0)))
    with pytest.raises(ReplayFormatError, match=r"e\.xml: row 2, column time/exact: duplicate "
                                                r"state: obstacle 4 has time 0 twice \(row 1\)"):
        load_commonroad(path)
    path.write_text("<commonRoad")
    with pytest.raises(ReplayFormatError, match=r"e\.xml: not well-formed XML"):
        load_commonroad(path)


OSM_NODES = [("1", 0, 2), ("2", 100, 2), ("3", 0, -2), ("4", 100, -2),
             ("5", 48, -50), ("6", 48, 50), ("7", 52, -50), ("8", 52, 50)]
CROSSING_OSM = ("<?xml version='1.0'?><osm version='0.6'>" + "".join(
    f"<node id='{i}' lat='0' lon='0'><tag k='local_x' v='{x}'/><tag k='local_y' v='{y}'/>"
    "</node>" for i, x, y in OSM_NODES)
    + "<way id='10'><nd ref='1'/><nd ref='2'/></way><way id='11'><nd ref='3'/><nd ref='4'/></way>"
    + "<way id='12'><nd ref='5'/><nd ref='6'/></way><way id='13'><nd ref='7'/><nd ref='8'/></way>"
    + "".join(f"<relation id='{r}'><member type='way' ref='{a}' role='left'/><member type='way' "
              f"ref='{b}' role='right'/><tag k='type' v='lanelet'/></relation>"
              for r, a, b in (("20", 10, 11), ("21", 12, 13)))
    + "</osm>")


def crossing(tmp_path: Path, frames: int = 30) -> tuple[Path, Path]:
    """Car 1 east on lanelet 20 (y = 0), car 2 north on lanelet 21 (x = 50), both 10 m/s,
    reaching the crossing together."""
    rows = []
    for f in range(1, frames + 1):
        rows.append([str(v) for v in (1, f, 100 * f, "car", 20 + (f - 1), 0, 10, 0, 0, 4, 1.8)])
        rows.append([str(v) for v in (2, f, 100 * f, "car", 50, -30 + (f - 1), 0, 10, np.pi / 2,
                                      4, 1.8)])
    rows.append([str(v) for v in (7, 1, 100, "pedestrian/bicycle", 5, 5, 1, 0, 0, 1, 1)])
    osm = tmp_path / "cross.osm"
    osm.write_text(CROSSING_OSM)
    return write_csv(tmp_path / "cross.csv", rows, INTERACTION_COLUMNS), osm


def test_interaction_crossing_gives_a_conflict_relation(tmp_path: Path) -> None:
    csv_path, osm = crossing(tmp_path)
    lane_map = load_lanelet2_osm(osm)
    (zone,) = lane_map.zones  # the two lanelets overlap in x 48..52, y -2..2
    assert (zone.a, zone.b) == ("20", "21")
    assert zone.a_span_m[0] == pytest.approx(48.0, abs=0.5)
    assert zone.a_span_m[1] == pytest.approx(52.0, abs=0.5)
    t = load_interaction_csv(csv_path, lane_map)
    assert t.n_vehicles == 2 and t.n_rows == 60
    assert t.dropped == {"agent_type 'pedestrian/bicycle' (not a vehicle)": 1}
    np.testing.assert_allclose(t.speed_mps, 10.0)
    scene = next(iter(replay_scenes(t, lane_map)))
    assert scene.lane == ["20", "21"] and scene.pairs.size == 0
    np.testing.assert_array_equal(scene.conflict_pairs, [[0, 1]])
    # fronts at x = 22 and y = -28: 26 m to the entry (48 and -2), exit after 4 m + 4 m more
    np.testing.assert_allclose(scene.conflict_entry_m, [[26.0, 26.0]], atol=0.5)
    np.testing.assert_allclose(scene.conflict_exit_m, [[34.0, 34.0]], atol=0.5)


def test_interaction_errors(tmp_path: Path) -> None:
    csv_path, _ = crossing(tmp_path, frames=5)
    lines = csv_path.read_text().splitlines()
    bad = tmp_path / "t.csv"
    bad.write_text("\n".join([lines[0], lines[3], lines[1]]) + "\n")  # track 1: 200 ms, 100 ms
    with pytest.raises(ReplayFormatError, match=r"t\.csv: row 3, column timestamp_ms: track "
                                                r"1's time 100 does not increase"):
        load_interaction_csv(bad)
    bad.write_text("\n".join([lines[0], lines[1], lines[3], lines[3]]) + "\n")
    with pytest.raises(ReplayFormatError, match=r"t\.csv: row 4, column timestamp_ms: duplicate "
                                                r"state: track 1 has time 200 twice \(row 3\)"):
        load_interaction_csv(bad)
    bad.write_text("\n".join([lines[0], lines[1].replace(",100,car", ",0.1,car")]) + "\n")
    with pytest.raises(ReplayFormatError, match=r"row 2, column timestamp_ms: 0.1 is not a "
                                                r"multiple of 100 ms"):
        load_interaction_csv(bad)
    kmh = [lines[0]] + [line.replace(",10,0,0,4", ",36,0,0,4") for line in lines[1:]]
    # car 1's vx in km/h (3.6 times its motion), car 2's in m/s: the pooled median is 2.3
    bad.write_text("\n".join(kmh) + "\n")
    with pytest.raises(ReplayFormatError, match=r"t\.csv: row \d+, column vx/vy: the recorded "
                                                r"speeds are 2\.30 times"):
        load_interaction_csv(bad)
    bad.write_text(lines[0].replace(",psi_rad", "") + "\n")
    with pytest.raises(ReplayFormatError, match=r"row 1 \(header\): missing column\(s\) "
                                                r"\['psi_rad'\]"):
        load_interaction_csv(bad)


def test_format_detection(tmp_path: Path) -> None:
    csv_path, osm = crossing(tmp_path, frames=3)
    assert detect_format(csv_path) == "interaction"
    assert detect_format(write_csv(tmp_path / "n.csv", [ngsim_row(1, 1, 0, 0, 1)])) == "ngsim"
    (tmp_path / "c.xml").write_text(XML.format(obstacles=obstacle(1, 0, 1, 10)))
    assert detect_format(tmp_path / "c.xml") == "commonroad"
    with pytest.raises(ReplayFormatError, match="XML without a <commonRoad> root"):
        detect_format(osm)
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ReplayFormatError, match=r"x\.csv: row 1 \(header\): neither"):
        load_recording(tmp_path / "x.csv")
    with pytest.raises(ReplayFormatError, match="--map applies to INTERACTION"):
        load_recording(tmp_path / "c.xml", osm)
    with pytest.raises(ReplayFormatError, match=r"nowhere\.osm: no such map file"):
        load_recording(csv_path, tmp_path / "nowhere.osm")
    with pytest.raises(ReplayFormatError, match=r"gone\.csv: no such file"):
        load_recording(tmp_path / "gone.csv")

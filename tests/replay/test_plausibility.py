"""Replay inputs a hostile or careless user gives: implausible magnitudes named by file, row
and column; files in other units read with ``units``; a UTF-8 byte-order mark; oversized
fields and text that is not UTF-8; XML entity expansion refused."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rarl_safe.cli import main
from scenarios.replay import (
    NGSIM_COLUMNS,
    ReplayFormatError,
    detect_format,
    load_commonroad,
    load_interaction_csv,
    load_lanelet2_osm,
    load_ngsim_csv,
)
from scenarios.replay.table import parse_units
from tests.replay.test_loaders import XML, crossing, ngsim_row, obstacle, write_csv

FT = 0.3048


def _ngsim(tmp_path: Path, **column: str) -> Path:
    rows = [ngsim_row(1, f, 6.0, 3.0 * f, 30.0) for f in range(1, 11)]
    for name, value in column.items():
        rows[4][NGSIM_COLUMNS.index(name)] = value
    return write_csv(tmp_path / "n.csv", rows)


@pytest.mark.parametrize(("column", "value", "message"), [
    ("v_length", "-15", "row 6, column v_length: -15 ft is not a plausible vehicle length"),
    ("v_length", "0", "column v_length: 0 ft is not a plausible vehicle length (0 to 90 ft)"),
    ("v_Width", "20", "row 6, column v_Width: 20 ft is not a plausible vehicle width "
                      "(0 to 16.4042 ft)"),
    ("v_Vel", "-3", "row 6, column v_Vel: -3 ft/s is not a plausible speed"),
    ("v_Acc", "100", "row 6, column v_Acc: 100 ft/s2 is not a plausible acceleration "
                     "(-49.2126 to 49.2126 ft/s2)"),
])
def test_implausible_ngsim_values_are_named(tmp_path: Path, column: str, value: str,
                                            message: str) -> None:
    with pytest.raises(ReplayFormatError, match=r"n\.csv") as err:
        load_ngsim_csv(_ngsim(tmp_path, **{column: value}))
    assert message in str(err.value) and "--units" in str(err.value)


def test_an_ngsim_export_in_si_reads_with_units(tmp_path: Path) -> None:
    feet = load_ngsim_csv(_ngsim(tmp_path))
    rows = [ngsim_row(1, f, 6.0 * FT, 3.0 * FT * f, 30.0 * FT) for f in range(1, 11)]
    for r in rows:
        r[NGSIM_COLUMNS.index("v_length")] = str(15.0 * FT)
        r[NGSIM_COLUMNS.index("v_Width")] = str(6.0 * FT)
    si = load_ngsim_csv(write_csv(tmp_path / "si.csv", rows),
                        units=parse_units("length=m,speed=m/s,accel=m/s2"))
    for name in ("x_m", "y_m", "speed_mps", "length_m", "width_m"):
        np.testing.assert_allclose(getattr(si, name), getattr(feet, name), atol=1e-9)


def test_units_are_checked() -> None:
    assert parse_units(" speed = km/h , length=ft") == {"speed": "km/h", "length": "ft"}
    with pytest.raises(ValueError, match="furlong"):
        parse_units("length=furlong")
    with pytest.raises(ValueError, match="QUANTITY=UNIT"):
        parse_units("mass=kg")


def test_interaction_in_km_h_and_cm(tmp_path: Path) -> None:
    csv_path, _ = crossing(tmp_path, frames=5)
    lines = csv_path.read_text().splitlines()
    base = load_interaction_csv(csv_path)
    kmh = tmp_path / "kmh.csv"
    kmh.write_text("\n".join([lines[0]] + [ln.replace(",10,0,", ",36,0,").replace(",0,10,",
                                                                                 ",0,36,")
                                           for ln in lines[1:]]) + "\n")
    with pytest.raises(ReplayFormatError, match=r"3\.60 times the speed of the motion"):
        load_interaction_csv(kmh)
    got = load_interaction_csv(kmh, units={"speed": "km/h"})
    np.testing.assert_allclose(got.speed_mps, base.speed_mps)
    big = tmp_path / "len.csv"
    big.write_text("\n".join([lines[0]] + [ln.replace(",4,1.8", ",450,1.8") for ln in lines[1:]])
                   + "\n")
    with pytest.raises(ReplayFormatError, match=r"len\.csv: row 2, column length: 450 m is not "
                                                r"a plausible vehicle length \(0 to 30 m\)"):
        load_interaction_csv(big)
    with pytest.raises(ValueError, match="no accel"):
        load_interaction_csv(csv_path, units={"accel": "ft/s2"})


def test_commonroad_speed_in_km_h(tmp_path: Path) -> None:
    path = tmp_path / "c.xml"
    path.write_text(XML.format(obstacles=obstacle(4, 0, 3.6, 129.6)))  # 36 m/s as km/h
    with pytest.raises(ReplayFormatError, match=r"c\.xml: row 1, column velocity/exact: 129\.6 "
                                                r"m/s is not a plausible speed"):
        load_commonroad(path)
    t, _ = load_commonroad(path, units={"speed": "km/h"})
    np.testing.assert_allclose(t.speed_mps, 36.0)
    with pytest.raises(ValueError, match="no length"):
        load_commonroad(path, units={"length": "ft"})


def test_a_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    plain = _ngsim(tmp_path)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    assert detect_format(bom) == "ngsim"
    np.testing.assert_array_equal(load_ngsim_csv(bom).y_m, load_ngsim_csv(plain).y_m)
    csv_path, osm = crossing(tmp_path, frames=5)
    bom_i = tmp_path / "bom_i.csv"
    bom_i.write_bytes(b"\xef\xbb\xbf" + csv_path.read_bytes())
    assert load_interaction_csv(bom_i).n_rows == load_interaction_csv(csv_path).n_rows
    bom_x = tmp_path / "bom.xml"
    bom_x.write_bytes(b"\xef\xbb\xbf" + XML.format(obstacles=obstacle(4, 0, 1, 10)).encode())
    assert detect_format(bom_x) == "commonroad"
    assert load_commonroad(bom_x)[0].n_rows == 2
    bom_osm = tmp_path / "bom.osm"
    bom_osm.write_bytes(b"\xef\xbb\xbf" + osm.read_bytes())
    assert len(load_lanelet2_osm(bom_osm).lanelets) == 2


def test_oversized_fields_and_bad_text_are_named(tmp_path: Path) -> None:
    path = _ngsim(tmp_path)
    lines = path.read_text().splitlines()
    huge = tmp_path / "huge.csv"
    huge.write_text("\n".join([*lines[:3], '"' + "9" * 200_000 + '"' + lines[3][1:], *lines[4:]])
                    + "\n")
    with pytest.raises(ReplayFormatError, match=r"huge\.csv: row 4: a field longer than 131072 "
                                                r"characters"):
        load_ngsim_csv(huge)
    latin = tmp_path / "latin.csv"
    latin.write_bytes(path.read_bytes().replace(b"us-101", b"\xe9us-101"))
    with pytest.raises(ReplayFormatError, match=r"latin\.csv: row \d+: not UTF-8 text"):
        load_ngsim_csv(latin)


LAUGHS = """<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;&lol;&lol;">
<!ENTITY lol3 "&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;&lol2;">]>
<commonRoad timeStepSize="0.1"><lanelet id="&lol3;"/></commonRoad>"""
EXTERNAL = """<?xml version="1.0"?>
<!DOCTYPE osm [<!ENTITY secret SYSTEM "file:///etc/passwd">]>
<osm version="0.6"><node id="1" lat="0" lon="0"><tag k="note" v="&secret;"/></node></osm>"""


def test_xml_entities_are_refused(tmp_path: Path) -> None:
    bomb = tmp_path / "bomb.xml"
    bomb.write_text(LAUGHS)
    with pytest.raises(ReplayFormatError, match=r"bomb\.xml: refused: the XML declares "
                                                r"entities"):
        load_commonroad(bomb)
    ext = tmp_path / "ext.osm"
    ext.write_text(EXTERNAL)
    with pytest.raises(ReplayFormatError, match=r"ext\.osm: refused"):
        load_lanelet2_osm(ext)


def test_replay_command_takes_units(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    csv_path, osm = crossing(tmp_path, frames=30)
    lines = csv_path.read_text().splitlines()
    kmh = tmp_path / "kmh.csv"
    kmh.write_text("\n".join([lines[0]] + [ln.replace(",10,0,", ",36,0,").replace(",0,10,",
                                                                                 ",0,36,")
                                           for ln in lines[1:]]) + "\n")
    assert main(["replay", str(kmh), "--map", str(osm), "--out", str(tmp_path / "a")]) == 2
    assert "3.60 times the speed of the motion" in capsys.readouterr().err
    assert main(["replay", str(kmh), "--map", str(osm), "--out", str(tmp_path / "b"),
                 "--units", "speed=km/h"]) == 0
    assert main(["replay", str(kmh), "--units", "speed=knots"]) == 2
    assert "knots" in capsys.readouterr().err


def test_a_tiny_recording_with_equal_interventions_replays(tmp_path: Path) -> None:
    """Two vehicles, two states each, speeds in km/h: the intervention histogram has a zero
    range (it used to fail with "Too many bins for data range")."""
    path = tmp_path / "tiny.xml"
    path.write_text(XML.format(obstacles=obstacle(4, 0, 3.6, 129.6) + obstacle(5, 20, 23.6,
                                                                               129.6)))
    assert main(["replay", str(path), "--out", str(tmp_path / "out"), "--units",
                 "speed=km/h"]) == 0
    assert (tmp_path / "out" / "interventions.png").exists()

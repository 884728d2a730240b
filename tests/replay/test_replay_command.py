"""``rarl-safe replay`` end to end: one shipped file of each format, and synthetic scenes
whose answer is known (a driver closing on a stopped car; two cars meeting at a crossing)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from rarl_safe.cli import main
from rarl_safe.replay import ReplayConfig, replay
from rarl_safe.replay.contexts import LANE_CHANGE
from scenarios.replay import load_recording, shipped_data
from tests.replay.test_loaders import crossing, ngsim_row, write_csv

KEYS = ("vehicles", "steps", "intervention_rate", "risk_mean", "barrier_violations")
PLOTS = ("risk_over_time.png", "interventions.png", "highest_risk.png")
SHIPPED = shipped_data()


def run(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> dict:
    out_dir = Path(argv[argv.index("--out") + 1])
    assert main(["replay", *map(str, argv)]) == 0
    printed = json.loads(capsys.readouterr().out.splitlines()[0])
    data = json.loads((out_dir / "replay.json").read_text())
    assert {k: data[k] for k in KEYS} == printed
    for name in PLOTS:
        assert (out_dir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (out_dir / "report.md").read_text()
    assert f"rate **{data['intervention_rate']:.4f}**" in report
    return data


@pytest.mark.parametrize(("rel", "fmt", "vehicles", "steps"), [
    ("commonroad/USA_Peach-4_8_T-1.xml", "commonroad", 9, 61),
    ("ngsim/ngsim_peachtree_excerpt.csv", "ngsim", 9, 553),
])
def test_replay_shipped_real_files(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                   rel: str, fmt: str, vehicles: int, steps: int) -> None:
    data = run(capsys, SHIPPED / rel, "--out", tmp_path)
    table, _, _ = load_recording(SHIPPED / rel)
    assert (data["format"], data["vehicles"], data["steps"]) == (fmt, vehicles, steps)
    assert data["vehicle_steps"] == table.n_rows
    assert 0.0 <= data["intervention_rate"] <= 1.0 and 0.0 < data["risk_mean"] < 1.0
    levels = data["interventions_by_risk_level"]
    assert sum(lv["samples"] for lv in levels) == table.n_rows
    assert sum(lv["interventions"] for lv in levels) == data["interventions"]
    ctx = data["context"]
    assert ctx["samples"] == table.n_rows and 0.0 <= ctx["accuracy"] <= 1.0
    assert sum(ctx["support"].values()) == table.n_rows


def test_replay_interaction_fixture_with_map(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    folder = SHIPPED / "interaction"
    data = run(capsys, folder / "vehicle_tracks_000.csv", "--map",
               folder / "TestScenarioForScripts.osm", "--out", tmp_path)
    # two cars on opposite lanes, never in each other's way: nothing to do for the shield
    assert (data["format"], data["vehicles"], data["steps"]) == ("interaction", 2, 100)
    assert data["interventions"] == 0 and data["barrier_violations"] == 0
    assert data["vehicle_steps_with_relations"] == 0
    assert data["context"]["recall"] == {"free_flow": pytest.approx(data["context"]["accuracy"])}


def test_driver_closing_on_a_stopped_car_violates_the_barrier(tmp_path: Path) -> None:
    # vehicle 1 at 40 ft/s (12.2 m/s) drives up to vehicle 2 standing 120 ft ahead and
    # brakes late; the shield (6 m/s^2 at most) would have braked earlier
    rows = []
    y, v = 0.0, 40.0
    for f in range(40):
        rows.append(ngsim_row(2, f, 6.0, 135.0, 0.0, preceding=0))
        rows.append(ngsim_row(1, f, 6.0, y, v, preceding=2))
        y += 0.1 * v
        v = v if f < 20 else max(v - 3.5, 0.0)
    path = write_csv(tmp_path / "stop.csv", rows)
    table, lane_map, _ = load_recording(path)
    samples, _, _ = replay(table, lane_map, ReplayConfig())
    mine = np.asarray(samples.vehicle) == "1"
    barrier = np.asarray(samples.barrier_m)[mine]
    assert np.isnan(np.asarray(samples.barrier_m)[~mine]).all()  # the stopped car leads no one
    assert (barrier < 0.0).any()  # the recorded approach left the safe set
    inter = np.asarray(samples.intervened)[mine]
    assert inter.any()
    first = int(np.flatnonzero(inter)[0])
    assert np.asarray(samples.shielded_mps2)[mine][first] < (
        np.asarray(samples.recorded_mps2)[mine][first] - 0.01)
    assert first < 21  # before the driver started braking


def test_crossing_at_the_same_time_is_a_conflict(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    csv_path, osm = crossing(tmp_path)
    data = run(capsys, csv_path, "--map", osm, "--out", tmp_path / "out")
    assert data["dropped_rows"] == {"agent_type 'pedestrian/bicycle' (not a vehicle)": 1}
    assert data["interventions"] > 0  # one of the two must yield
    assert data["vehicle_steps_with_relations"] > 0


def test_same_seed_same_replay_and_config_checks(tmp_path: Path) -> None:
    csv_path, osm = crossing(tmp_path, frames=10)
    table, lane_map, _ = load_recording(csv_path, osm)
    a, _, _ = replay(table, lane_map, ReplayConfig(seed=3))
    b, _, _ = replay(table, lane_map, ReplayConfig(seed=3))
    np.testing.assert_equal(dataclasses.asdict(a), dataclasses.asdict(b))  # nan == nan here
    mean, _, _ = replay(table, lane_map, ReplayConfig(risk_statistic="mean"))
    assert mean.risk == mean.risk_mean != a.risk
    cfg = ReplayConfig.from_dict({"seed": 2, "shield": {"accel_min_mps2": -7.0}})
    assert cfg.seed == 2 and cfg.shield.accel_min_mps2 == -7.0
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['sed'\]"):
        ReplayConfig.from_dict({"sed": 2})
    with pytest.raises(ValueError, match="risk_bins must increase from 0 to 1"):
        ReplayConfig(risk_bins=(0.0, 0.5, 0.4, 1.0))


def test_recorded_lane_change_is_labelled_and_checked(tmp_path: Path) -> None:
    # vehicle 1 moves from lane 2 to lane 1 (left) at frame 10, 30 ft ahead of vehicle 3
    rows = []
    for f in range(30):
        lane = 2 if f < 10 else 1
        rows.append(ngsim_row(1, f, 18.0 if lane == 2 else 6.0, 100.0 + 3.0 * f, 30.0,
                              lane=lane))
        rows.append(ngsim_row(3, f, 6.0, 70.0 + 3.0 * f, 30.0, lane=1))
    table, lane_map, _ = load_recording(write_csv(tmp_path / "lc.csv", rows))
    samples, _, _ = replay(table, lane_map, ReplayConfig())
    one = np.asarray(samples.vehicle) == "1"
    change = np.asarray(samples.lane_change)[one]
    assert change.tolist().count(1) == 1 and int(np.flatnonzero(change)[0]) == 9
    derived = np.asarray(samples.derived_context)[one]
    assert (derived[10:30] == LANE_CHANGE).sum() == 20  # 2 s after the change
    assert (derived[:10] != LANE_CHANGE).all()


def test_bad_file_is_a_clear_cli_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                       ) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert main(["replay", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "bad.csv: row 1 (header)" in capsys.readouterr().err

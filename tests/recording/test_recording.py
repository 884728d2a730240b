"""Recordings (``--record``): the recorder's arrays, the file round trip, byte-identical
recordings of a seeded SUMO run, and a replay's recording against its summary."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from rarl_safe.recording import (
    COLLIDED,
    CONTROLLED,
    FALLBACK,
    INTERVENED,
    Recorder,
    load_recording,
    resolve_net,
)
from scenarios.replay import shipped_data


def _two_frames() -> Recorder:
    rec = Recorder({"source": "test"}, dt_s=0.1)
    rec.frame(0.0, ["a", "b"], [[0, 0], [10, 0]], [0, 0], [5, 5], [2, 2], [10, 9],
              risk=[0.1, 0.2], controlled=[True, False], intervened=[True, False])
    rec.frame(0.1, ["b", "c"], [[11, 0], [20, 3]], [0, 1.5], [5, 4], [2, 1.8], [9, 8],
              lane_change=[0, 1])
    rec.collision("c", "b", at_fault=None)
    return rec


def test_recorder_arrays_and_collision_flags() -> None:
    r = _two_frames().recording()
    assert r.frames == 2 and r.frame_start.tolist() == [0, 2, 4]
    assert r.vehicle_ids.tolist() == ["a", "b", "c"] and r.vehicle.tolist() == [0, 1, 1, 2]
    assert r.flags[0] == CONTROLLED | INTERVENED and r.flags[1] == 0
    assert r.flags[2] & COLLIDED and r.flags[3] & COLLIDED
    assert np.isnan(r.risk[2:]).all() and r.lane_change.tolist() == [0, 0, 0, 1]
    assert r.collision_frame.tolist() == [1]
    assert r.collision_vehicles.tolist() == [[2, 1]] and r.collision_at_fault.tolist() == [-1]
    assert r.collision_xy_m.tolist() == [[11.0, 0.0]]  # at the victim


def test_mark_sets_flags_of_the_last_frame_afterwards() -> None:
    rec = _two_frames()
    rec.mark(["c", "b"], intervened=[True, False], fallback=[False, True])
    r = rec.recording()
    assert r.flags[3] & INTERVENED and not r.flags[2] & INTERVENED
    assert r.flags[2] & FALLBACK and not r.flags[3] & FALLBACK
    with pytest.raises(ValueError, match="vehicle 'a' is not in the last frame"):
        rec.mark(["a"], intervened=[True])


def test_recorder_rejects_misaligned_arrays() -> None:
    rec = Recorder({}, dt_s=0.1)
    with pytest.raises(ValueError, match="speed_mps has 1 entries for 2 vehicles"):
        rec.frame(0.0, ["a", "b"], [[0, 0], [1, 0]], [0, 0], [5, 5], [2, 2], [1.0])
    with pytest.raises(ValueError, match="collision before the first frame"):
        rec.collision("a", "b", None)


def test_save_load_round_trip_is_byte_stable(tmp_path: Path) -> None:
    a = _two_frames().recording().save(tmp_path / "a.npz")
    b = _two_frames().recording().save(tmp_path / "b.npz")
    assert a.read_bytes() == b.read_bytes()
    back = load_recording(a)
    assert back.meta["dt_s"] == 0.1 and back.meta["source"] == "test"
    assert back.centre_m.tolist() == _two_frames().recording().centre_m.tolist()
    with pytest.raises(ValueError, match="is not a recording"):
        (tmp_path / "bad.npz").write_text("no")
        load_recording(tmp_path / "bad.npz")


def test_replay_recording_matches_the_summary(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    from rarl_safe.cli import main

    src = shipped_data() / "commonroad" / "USA_Peach-4_8_T-1.xml"
    assert main(["replay", str(src), "--out", str(tmp_path), "--record"]) == 0
    data = json.loads((tmp_path / "replay.json").read_text())
    r = load_recording(tmp_path / "recording.npz")
    assert r.meta["source"] == "replay" and r.meta["net_file"] is None
    assert r.frames == data["steps"] and len(r.vehicle) == data["vehicle_steps"]
    assert int(np.count_nonzero(r.flags & INTERVENED)) == data["interventions"]
    assert len(r.lanes()) > 0 and np.isfinite(r.risk).all()


@pytest.mark.parametrize("shielded", [True, False])
def test_seeded_sumo_recording_is_identical_across_runs(tmp_path: Path, shielded: bool) -> None:
    pytest.importorskip("libsumo")
    from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield

    cfg = ShieldRunConfig(scenario="highway-merge-v0", controller="careless", steps=150,
                          seed=3, shielded=shielded)
    first, second = (run_shield(cfg, record=True) for _ in range(2))
    paths = [res["recording"].save(tmp_path / f"{k}.npz") for k, res in
             enumerate((first, second))]
    digests = {hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}
    assert len(digests) == 1
    r = load_recording(paths[0])
    assert r.frames == cfg.steps and resolve_net(r.meta) is not None
    assert first["controlled_vehicle_steps"] > 0 and r.vehicle_ids.size > 5
    controlled = r.flags & CONTROLLED > 0
    assert int(np.count_nonzero(controlled)) == first["controlled_vehicle_steps"]
    either = round(first["intervention_rate"] * first["controlled_vehicle_steps"])
    assert int(np.count_nonzero(r.flags & INTERVENED)) == either
    assert np.isfinite(r.risk).all() and (r.width_m > 0).all()
    assert np.isfinite(r.heading_rad).all()
    assert len(r.collision_frame) == first["collisions_total"]

"""``rarl-safe shield``'s liveness figures: the human-only reference (``--av-share 0``), the
deadlock metrics and the 5-minute windows (rarl_safe/shielded_sumo/run/windows.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("libsumo")

from rarl_safe.cli import main
from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield
from rarl_safe.shielded_sumo.run.windows import WindowLog


def test_human_only_reference_runs_with_liveness_metrics(tmp_path: Path) -> None:
    out = tmp_path / "human"
    assert main(["shield", "--scenario", "roundabout-v0", "--controller", "idm", "--steps",
                 "300", "--av-share", "0", "--out", str(out)]) == 0
    doc = json.loads((out / "summary.json").read_text())
    assert doc["controlled_vehicle_steps"] == 0 and doc["collisions_at_fault"] == 0
    assert doc["deadlock_s"] == 0.0 and doc["vehicles_stuck_60s"] == 0
    assert doc["deadlocks"] == []
    assert doc["warmup_ms"] > 0  # the kernels were warmed before the first timed step
    (win,) = doc["windows"]  # 30 s: one partial window
    assert win["end_s"] == pytest.approx(30.0) and win["vehicles_end"] > 0
    assert win["mean_speed_mps"] > 1.0 and win["mean_speed_controlled_mps"] is None
    assert win["rss_mb"] > 0
    with pytest.raises(ValueError, match="av_share"):
        ShieldRunConfig(scenario="roundabout-v0", controller="idm", av_share=-0.1)


def test_stop_when_ends_a_run_early_and_says_where() -> None:
    cfg = ShieldRunConfig(scenario="highway-merge-v0", controller="idm", steps=200,
                          shielded=False)
    got = run_shield(cfg, stop_when=lambda world: world.time_s >= 5.0)
    assert got["stopped_at_step"] == 50 and len(got["step_rows"]) == 50
    assert got["simulated_s"] == pytest.approx(5.0)


def test_windows_split_time_and_count_per_window() -> None:
    import numpy as np

    log = WindowLog(window_s=10.0)
    for k in range(1, 26):  # 25 steps of 1 s: windows [0, 10], [10, 20], [20, 25]
        log.step(float(k), np.array([2.0, 4.0]), np.array([True, False]), arrived=1,
                 at_fault=int(k == 12), shield_ms=float(k), risk_ms=1.0, deadlock_s=0.0)
    w = log.close()
    assert [x["end_s"] for x in w] == [10.0, 20.0, 25.0]
    assert [x["outflow_veh_per_h"] for x in w] == pytest.approx([3600.0] * 3)  # 1 per s
    assert [x["collisions_at_fault"] for x in w] == [0, 1, 0]
    assert w[0]["mean_speed_mps"] == 3.0 and w[0]["mean_speed_controlled_mps"] == 2.0
    assert w[1]["shield_ms"]["max"] == 20.0 and w[2]["shield_ms"]["p50"] == 23.0

"""``benchmarks/targets.py``: every stated target marked MET or MISSED, exit 1 on a miss."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _targets() -> Any:
    spec = importlib.util.spec_from_file_location("bench_targets", ROOT / "benchmarks" /
                                                  "targets.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_missed_targets_are_marked(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    targets = _targets()
    (tmp_path / "env_step.json").write_text(json.dumps(
        {"target_ratio": 0.5, "median_ratio": 0.6, "min_ratio": 0.3}))
    (tmp_path / "shield_controllers.json").write_text(json.dumps(
        {"shielded_at_fault_total": 0, "throughput_target": {"applies": 4, "met": 4}}))
    assert targets.main([str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "MET       env_step: env / bare steps per s, median row = 0.6" in out
    assert "MISSED    env_step: env / bare steps per s, worst row = 0.3 (target >= 0.5)" in out
    assert "NO RESULT shield_latency.json" in out and "1 target(s) MISSED" in out
    (tmp_path / "env_step.json").write_text(json.dumps(
        {"target_ratio": 0.5, "median_ratio": 0.6, "min_ratio": 0.55}))
    (tmp_path / "shield_latency.json").write_text(json.dumps(
        {"rows": [{"n_vehicles": 1000, "ratio_filter_qp_osqp_over_bare_osqp": 1.2,
                   "ratio_cvxpy_solve_over_filter_qp_osqp": 5.0}],
         "libsumo_medium_highway_step_s": None}))
    assert targets.main([str(tmp_path)]) == 0
    assert "every target met" in capsys.readouterr().out

"""The Ray backend on a local Ray: one task per run, retries ours, results in place."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from rarl_safe.experiments.profiles import PROFILES
from rarl_safe.experiments.sweep import SweepOptions, run_sweep

ray = pytest.importorskip("ray")
ROOT = Path(__file__).resolve().parents[2]


# About 12 s on the 2-core VM when lightly loaded (70 s under a load average of 8), so it
# stays in the default suite.
def test_ray_backend_trains_retries_and_reports(tmp_path: Path) -> None:
    fields = PROFILES["smoke"].narrowed(methods=["mappo", "macpo"], shields=[True]).spec_fields()
    fields[0]["config_overrides"] = {"fail_attempts": 1}
    fields[1]["config_overrides"] = {"fail_attempts": 5}
    # The Ray workers must import the test double from the repository root.
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": path}})
    try:
        options = SweepOptions(backend="ray", learner_module="tests.experiments.fake_learner")
        summary = run_sweep(fields, tmp_path, options)
    finally:
        ray.shutdown()
    first, second = summary.outcomes.values()
    assert (first.status, first.attempts) == ("done", 2)
    assert "fake failure on call 1" in first.errors[0]
    assert (second.status, second.attempts) == ("failed", 2)
    run_dir = tmp_path / "runs" / first.run_id
    result = json.loads((run_dir / "result.json").read_text())
    assert result["spec"]["method"] == "mappo"
    # each attempt ran in its own worker process (max_calls=1)
    pids = (run_dir / "calls.log").read_text().split()
    assert len(pids) == 2 and pids[0] != pids[1]
    failures = json.loads((tmp_path / "failures.json").read_text())
    assert [f["run_id"] for f in failures] == [second.run_id]

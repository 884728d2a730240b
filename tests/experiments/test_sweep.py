"""The sweep machinery against the fake learner: retries, failure reports, resume after a kill."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rarl_safe.experiments.profiles import PROFILES
from rarl_safe.experiments.report import build_report
from rarl_safe.experiments.sweep import SweepOptions, run_sweep

FAKE = "tests.experiments.fake_learner"
ROOT = Path(__file__).resolve().parents[2]


def _fields(n: int, **overrides: object) -> list[dict[str, object]]:
    fields = PROFILES["smoke"].narrowed(methods=["mappo", "mappo-l", "macpo"]).spec_fields()[:n]
    for f in fields:
        f["config_overrides"] = dict(overrides)
    return fields


def _calls(run_dir: Path) -> int:
    path = run_dir / "calls.log"
    return len(path.read_text().splitlines()) if path.exists() else 0


def test_failed_run_is_retried_then_reported(tmp_path: Path) -> None:
    fields = _fields(3)
    fields[0]["config_overrides"] = {"fail_attempts": 1}  # succeeds on the retry
    fields[1]["config_overrides"] = {"crash_attempts": 9}  # hard crash every time
    options = SweepOptions(learner_module=FAKE, max_cpus=2, retries=1)
    summary = run_sweep(fields, tmp_path, options)
    ids = list(summary.outcomes)
    assert summary.outcomes[ids[0]].status == "done"
    assert summary.outcomes[ids[0]].attempts == 2
    assert "fake failure on call 1" in summary.outcomes[ids[0]].errors[0]
    assert summary.outcomes[ids[1]].status == "failed"
    assert summary.outcomes[ids[1]].attempts == 2
    assert all("exited with code 3" in e for e in summary.outcomes[ids[1]].errors)
    assert summary.outcomes[ids[2]].status == "done"
    assert _calls(tmp_path / "runs" / ids[1]) == 2
    failures = json.loads((tmp_path / "failures.json").read_text())
    assert [f["run_id"] for f in failures] == [ids[1]]
    assert failures[0]["attempts"] == 2 and len(failures[0]["errors"]) == 2
    stored = json.loads((tmp_path / "summary.json").read_text())
    assert stored["failed"] == [ids[1]] and stored["done"] == 2
    report = build_report(tmp_path, n_boot=200)
    assert report.runs == 2 and report.failed == [ids[1]]
    header = (tmp_path / "tables" / "table3_overall.md").read_text()
    assert f"Failed runs, not in the figures (1):** {ids[1]}" in header


def test_zero_retries_fails_at_once(tmp_path: Path) -> None:
    fields = _fields(1, fail_attempts=1)
    summary = run_sweep(fields, tmp_path, SweepOptions(learner_module=FAKE, retries=0))
    (outcome,) = summary.outcomes.values()
    assert outcome.status == "failed" and outcome.attempts == 1


def test_finished_runs_are_skipped(tmp_path: Path) -> None:
    fields = _fields(2)
    options = SweepOptions(learner_module=FAKE, max_cpus=2)
    first = run_sweep(fields, tmp_path, options)
    assert first.count("done") == 2
    again = run_sweep(fields, tmp_path, options)
    assert again.count("skipped") == 2 and again.count("done") == 0
    for run_id in first.outcomes:
        assert _calls(tmp_path / "runs" / run_id) == 1


def test_mixed_budgets_are_refused(tmp_path: Path) -> None:
    fields = _fields(1)
    run_sweep(fields, tmp_path, SweepOptions(learner_module=FAKE))
    other = [dict(fields[0], total_env_steps=800, method="mappo-l")]
    with pytest.raises(ValueError, match="another --out directory"):
        run_sweep(other, tmp_path, SweepOptions(learner_module=FAKE))


@pytest.mark.parametrize("broken", ['{"spec": {"total_env_steps": NaN}', "{\"spec\": {", "[]"])
def test_a_broken_result_is_named(tmp_path: Path, broken: str) -> None:
    fields = _fields(2)
    first = run_sweep(fields, tmp_path, SweepOptions(learner_module=FAKE, max_cpus=2))
    bad = tmp_path / "runs" / next(iter(first.outcomes)) / "result.json"
    bad.write_text(broken)
    with pytest.raises(ValueError, match=rf"{bad}: not (valid JSON|a run result)"):
        run_sweep(fields, tmp_path, SweepOptions(learner_module=FAKE, max_cpus=2))
    with pytest.raises(ValueError, match=rf"{bad}: not (valid JSON|a run result)"):
        build_report(tmp_path, n_boot=200)


def test_options_are_checked() -> None:
    with pytest.raises(ValueError, match="'cluster'"):
        SweepOptions(backend="cluster")
    with pytest.raises(ValueError, match="needs --backend ray"):
        SweepOptions(address="10.0.0.1:6379")
    with pytest.raises(ValueError, match="retries"):
        SweepOptions(retries=-1)


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killed_sweep_resumes_without_redoing_finished_runs(tmp_path: Path, sig: int) -> None:
    out = tmp_path / "sweep"
    # each fake run sleeps 2 s: a run started just before the kill must not be able to finish
    # while the sweep tears its workers down, even on a loaded machine (0.7 s was not enough
    # with both CPUs busy)
    cmd = [sys.executable, "-m", "tests.experiments.sweep_driver", str(out), "2.0", "5"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, text=True)
    runs = out / "runs"
    deadline = time.monotonic() + 60
    # Kill once some run has finished and another one started after it (so that one has a
    # whole run of sleeping left and cannot finish before the kill lands).
    while time.monotonic() < deadline:
        finished = list(runs.glob("*/result.json")) if runs.exists() else []
        last_finish = max((p.stat().st_mtime for p in finished), default=None)
        if last_finish is not None and any(
            p.stat().st_mtime > last_finish and not (p.parent / "result.json").exists()
            for p in runs.glob("*/calls.log")
        ):
            break
        time.sleep(0.05)
    else:
        proc.kill()
        pytest.fail("the sweep did not get going")
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=30)
    if sig == signal.SIGTERM:
        assert proc.returncode == 130, err
        assert "sweep interrupted" in err
    finished_before = {p.parent.name for p in runs.glob("*/result.json")}
    unfinished = {p.parent.name for p in runs.glob("*/calls.log")} - finished_before
    assert finished_before and unfinished
    # The workers of the killed sweep die with it (no orphan keeps training).
    # (a run directory made just before the kill may have no calls.log yet: no worker ran)
    pids = [int(x) for log in runs.glob("*/calls.log") for x in log.read_text().split()]
    deadline = time.monotonic() + 10
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids)
    # No partial result: the report sees exactly the finished runs.
    assert build_report(out, n_boot=200, plots=False).runs == len(finished_before)
    rows = (out / "results.csv").read_text().splitlines()[1:]
    assert {r.split(",")[0] for r in rows} == finished_before
    # Restart: the finished runs are not trained again, the rest are.
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "already finished (skipped)" in done.stderr
    assert len(list(runs.glob("*/result.json"))) == 5
    for run_id in finished_before:
        assert _calls(runs / run_id) == 1
    for run_id in unfinished:
        assert _calls(runs / run_id) == 2
    summary = json.loads((out / "summary.json").read_text())
    assert summary["skipped_already_finished"] == len(finished_before)
    assert summary["done"] == 5 - len(finished_before)

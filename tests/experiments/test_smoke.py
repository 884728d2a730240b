"""``rarl-safe compare --profile smoke`` end to end with the real learners (all methods).

Runs every method with and without the shield on one scenario with tiny budgets, then checks
the tables and plots for content (rows, columns, finite values), not only for existence.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest

from rarl_safe.cli import main
from rarl_safe.experiments.profiles import METHODS, PROFILES

TABLES = ("table3_overall", "table4_per_scenario", "table5_macro")
# Figures that every run must produce as finite numbers (the rest may be NaN by definition,
# e.g. a reduction against a reference with no collisions, or no interval with one seed).
ALWAYS_FINITE = (
    "collisions_per_episode", "at_fault_collisions_per_episode", "cost_mean",
    "throughput_veh_per_h", "context_accuracy", "return_final", "intervention_rate",
)


def test_learner_methods_match_the_profiles() -> None:
    from rarl_safe.learners import METHODS as LEARNER_METHODS

    assert LEARNER_METHODS == METHODS


def test_smoke_profile_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    profile = PROFILES["smoke"]
    out = tmp_path / "smoke"
    assert main(["compare", "--profile", "smoke", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    n_runs = len(profile.spec_fields())
    assert f"{n_runs} runs trained, 0 already finished, 0 failed" in printed
    assert json.loads((out / "failures.json").read_text()) == []
    # the command is recorded under the program's name, with the arguments main() was given
    command = json.loads((out / "sweep.json").read_text())["command"]
    assert command == f"rarl-safe compare --profile smoke --out {out}"
    variants = {(m, s) for m in METHODS for s in ("on", "off")}
    for name in TABLES:
        with (out / "tables" / f"{name}.csv").open() as f:
            rows = list(csv.DictReader(f))
        keyed = {(r["method"], r["shield"]) for r in rows}
        assert keyed == variants, name
        for row in rows:
            for figure in ALWAYS_FINITE:
                assert math.isfinite(float(row[figure])), (name, row["method"], figure)
            if name != "table4_per_scenario":
                assert math.isfinite(float(row["convergence_env_steps"]))
                if (row["method"], row["shield"]) != ("mappo", "off"):
                    assert math.isfinite(float(row["convergence_ratio"]))
            assert 0.0 <= float(row["context_accuracy"]) <= 1.0
        md = (out / "tables" / f"{name}.md").read_text()
        assert md.count("\n| ") >= len(variants)
        for method in METHODS:
            assert f"| {method} | on |" in md or f"| {profile.scenarios[0]} | {method} | on |" in md
    shielded = [r for r in csv.DictReader((out / "tables" / "table3_overall.csv").open())
                if r["shield"] == "on"]
    assert all(float(r["intervention_rate"]) >= 0.0 for r in shielded)
    with (out / "results.csv").open() as f:
        results = list(csv.DictReader(f))
    assert len({r["run_id"] for r in results}) == n_runs
    for name in ("learning_curves", "frontier", "per_scenario", "recognition", "lambda"):
        assert (out / "plots" / f"{name}.png").stat().st_size > 10_000, name
    # the tidy per-run record carries spec, config, versions and revision
    run_dir = next(p for p in (out / "runs").iterdir() if p.is_dir())
    record = json.loads((run_dir / "metrics.json").read_text())
    assert record["spec"]["total_env_steps"] == profile.budget.total_env_steps
    assert record["config"] and record["versions"]
    # restart: nothing is retrained, the report is rebuilt from the stored results
    assert main(["compare", "--profile", "smoke", "--out", str(out)]) == 0
    assert f"0 runs trained, {n_runs} already finished" in capsys.readouterr().out

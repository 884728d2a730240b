"""``rarl-safe compare`` / ``rarl-safe report`` argument handling and the profiles."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from rarl_safe.cli import main
from rarl_safe.experiments.metrics import METRICS
from rarl_safe.experiments.profiles import METHODS, PROFILES, Budget, Profile
from rarl_safe.experiments.sweep import SweepOptions, run_sweep


@pytest.mark.parametrize("argv", [["compare", "--help"], ["report", "--help"]])
def test_help(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 0
    assert "usage: rarl-safe" in capsys.readouterr().out


def test_unknown_values_are_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "--profile", "smoke", "--methods", "ppo", "--out", str(tmp_path)]) == 2
    assert "unknown methods ['ppo']" in capsys.readouterr().err
    assert main(["compare", "--scenarios", "mars-v0", "--out", str(tmp_path)]) == 2
    assert "mars-v0" in capsys.readouterr().err
    assert main(["compare", "--seeds", "0", "--out", str(tmp_path)]) == 2
    assert "argument --seeds: '0': must be an integer >= 1" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "nowhere")]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert main(["report", str(tmp_path)]) == 2
    assert "no runs/ folder" in capsys.readouterr().err
    (tmp_path / "runs").mkdir()
    assert main(["report", str(tmp_path)]) == 2
    assert "no finished runs" in capsys.readouterr().err


def test_profiles_cover_the_required_grids() -> None:
    paper, quick, smoke = PROFILES["paper"], PROFILES["quick"], PROFILES["smoke"]
    assert paper.methods == METHODS and len(paper.scenarios) == 3 and len(paper.demands) == 3
    assert paper.seeds >= 5 and set(paper.shields) == {True, False}
    assert quick.methods == METHODS and len(quick.scenarios) == 3
    assert set(quick.shields) == {True, False}
    assert smoke.methods == METHODS and len(smoke.scenarios) >= 1
    runs = paper.spec_fields()
    assert len(runs) == 6 * 2 * 3 * 3 * 5
    assert len({(r["method"], r["scenario"], r["demand"], r["shield"], r["seed"]) for r in runs}) \
        == len(runs)


def test_profile_and_budget_validation() -> None:
    with pytest.raises(ValueError, match="eval_every_steps"):
        Budget(total_env_steps=100, eval_every_steps=200, eval_episodes=1, episode_s=10.0)
    with pytest.raises(ValueError, match=r"total_env_steps must be in \[1, "):
        Budget(total_env_steps=0, eval_every_steps=1, eval_episodes=1, episode_s=10.0)
    budget = Budget(total_env_steps=100, eval_every_steps=50, eval_episodes=1, episode_s=10.0)
    with pytest.raises(ValueError, match="unknown config_overrides"):
        Profile("x", "x", budget, config_overrides={"ppo": {}})
    with pytest.raises(ValueError, match="duplicates"):
        PROFILES["smoke"].narrowed(methods=["mappo", "mappo"])
    narrowed = PROFILES["smoke"].narrowed(methods=["mappo"], shields=[False], seeds=2)
    assert [(f["method"], f["shield"], f["seed"]) for f in narrowed.spec_fields()] == [
        ("mappo", False, 0), ("mappo", False, 1)
    ]
    assert narrowed.budget == PROFILES["smoke"].budget


def test_report_command_rebuilds_from_stored_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fields = PROFILES["smoke"].narrowed(methods=["mappo-l", "mappo"], seeds=2).spec_fields()
    run_sweep(fields, tmp_path, SweepOptions(learner_module="tests.experiments.fake_learner"))
    assert main(["report", str(tmp_path), "--n-boot", "200"]) == 0
    assert "report: 8 finished runs" in capsys.readouterr().out
    with (tmp_path / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8 * len(METRICS)  # one row per run and metric
    assert {r["metric"] for r in rows} >= {"collisions_per_mvkm", "convergence_env_steps"}
    with (tmp_path / "tables" / "table3_overall.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [(r["method"], r["shield"]) for r in table] == [
        ("mappo-l", "on"), ("mappo-l", "off"), ("mappo", "on"), ("mappo", "off")
    ]
    for row in table:
        assert row["n_seeds"] == "2"
        key = "throughput_veh_per_h"
        low, value, high = (float(row[f"{key}{s}"]) for s in ("_ci_low", "", "_ci_high"))
        assert low <= value <= high and math.isfinite(value)
    before = (tmp_path / "tables" / "table3_overall.csv").read_text()
    assert main(["report", str(tmp_path), "--n-boot", "200"]) == 0
    assert (tmp_path / "tables" / "table3_overall.csv").read_text() == before  # seeded
    run_dir = next((tmp_path / "runs").iterdir())
    tidy = (run_dir / "metrics.csv").read_text()
    assert "meta,git_revision," in tidy and "version,numpy," in tidy and "config,lr," in tidy
    for name in ("learning_curves", "frontier", "per_scenario", "recognition", "lambda"):
        assert (tmp_path / "plots" / f"{name}.png").stat().st_size > 10_000

"""``rarl-safe compare`` with a warm start, the ``idm`` reference and the from-scratch arm, end
to end with the real learners on a tiny grid (slow: several minutes on 2 cores)."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import pytest

from rarl_safe.cli import main
from rarl_safe.experiments import profiles
from rarl_safe.experiments.profiles import Budget, Profile, WarmStart

pytestmark = pytest.mark.slow

TINY = Profile(
    name="smoke", description="tiny warm-started grid",
    budget=Budget(total_env_steps=300, eval_every_steps=150, eval_episodes=1, episode_s=15.0),
    methods=("drarl", "mappo"), scenarios=("highway-merge-v0",), demands=("medium",), seeds=2,
    config_overrides={"mappo": {"rollout_steps": 100},
                      "drarl": {"learning_starts": 100, "batch_size": 64, "eps_decay_steps": 200}},
    warm_start=WarmStart(steps=300, rounds=1, episode_s=15.0),
    scratch_methods=("mappo",), reference_controller="idm",
)


@pytest.mark.parametrize("action_base", ["none", "idm"])  # idm: the quick/standard layout
def test_warm_started_compare_end_to_end(action_base: str, tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    tiny = dataclasses.replace(TINY, config_overrides={
        m: {**dict(TINY.config_overrides.get(m, {})), "action_base": action_base}
        for m in TINY.methods})
    monkeypatch.setitem(profiles.PROFILES, "smoke", tiny)
    out = tmp_path / "tiny"
    assert main(["compare", "--profile", "smoke", "--out", str(out), "--from-scratch"]) == 0
    printed = capsys.readouterr().out
    # the grid's 8 and the from-scratch arm's 4; idm's 2 evaluated on the same seeds
    assert "12 runs trained (+ 2 reference runs evaluated), 0 already finished, 0 failed" \
        in printed
    # one warm start, and every run of the grid fitted to it (path relative to DIR)
    (task,) = TINY.pretrain_tasks()
    assert (out / task.init_path() / "demos.npz").is_file()
    results = [json.loads(p.read_text()) for p in (out / "runs").glob("*/result.json")]
    assert len(results) == 8
    assert {r["spec"]["init"] for r in results} == {task.init_path()}
    assert all(r["warm_start"] for r in results)  # the fit's statistics: it happened
    assert {r["config"]["action_base"] for r in results} == {action_base}
    scratch = [json.loads(p.read_text()) for p in (out / "scratch" / "runs").glob("*/result.json")]
    assert len(scratch) == 4 and {r["spec"]["init"] for r in scratch} == {None}
    # eq. 18's running sums are in every training episode's log row
    rows = results[0]["train_log"]
    assert rows and all(row["step_reward_n"] > 0 for row in rows)
    # the reference: idm, shield on and off, evaluated like the runs
    refs = list((out / "reference" / "runs").glob("*/result.json"))
    assert len(refs) == 2
    with (out / "tables" / "table5_macro.csv").open() as f:
        macro = list(csv.DictReader(f))
    for row in macro:
        assert 0.0 < float(row["context_majority_rate"]) <= 1.0
        assert 0.0 <= float(row["context_recogniser_accuracy"]) <= 1.0
        assert math.isfinite(float(row["stability_step_reward_var"]))
    readme = (out / "README.md").read_text()
    for section in ("## The seed's claims", "## What came out", "## Sanity reference: `idm`",
                    "## Scenario recognition (eq. 17)", "## What the warm start changes",
                    "no difference between methods can be significant"):
        assert section in readme, section
    assert f"warm start: `{task.init_path()}`" in readme  # relative: no path of this machine

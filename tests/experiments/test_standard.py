"""The standard profile's grid, warm start, reference and scratch arm; eq. 18 from per-step
training rewards; the recognition baselines; the wall-time estimate from measured costs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from rarl_safe.experiments.budget import estimate
from rarl_safe.experiments.metrics import run_metrics, stability_step_reward_var
from rarl_safe.experiments.profiles import PROFILES, WarmStart
from rarl_safe.experiments.stages import PretrainTask, ReferenceTask, RunSpec


def _row(env_steps: int, rewards: list[float]) -> dict[str, Any]:
    r = np.asarray(rewards)
    return {"env_steps": env_steps, "step_reward_n": float(r.size),
            "step_reward_sum": float(r.sum()), "step_reward_sq_sum": float((r * r).sum())}


def test_eq18_pools_the_per_step_rewards_of_the_second_half() -> None:
    first = [100.0, -100.0]  # before total / 2: left out
    late_a, late_b = [1.0, 2.0, 3.0], [4.0, 6.0]
    log = [_row(400, first), _row(600, late_a), _row(1000, late_b)]
    assert stability_step_reward_var(log, 1000) == pytest.approx(
        float(np.var(late_a + late_b, ddof=1)))
    # rows of results without the sums (older runs) are skipped; nothing left gives NaN
    assert math.isnan(stability_step_reward_var([{"env_steps": 900}], 1000))
    assert math.isnan(stability_step_reward_var([_row(900, [1.0])], 1000))


def test_recognition_baselines_come_from_the_final_evaluation() -> None:
    ev = {"env_steps": 100, "episodes": 1, "return_mean": 0.0, "collisions_total": 0,
          "collisions_at_fault": 0, "vehicle_km": 1.0, "fallback_steps": 0, "cost_mean": 0.0,
          "throughput_veh_per_h": 0.0, "context_accuracy": 0.5, "constraint_violation_rate": 0.0,
          "intervention_rate": 0.0, "mean_speed_mps": 1.0, "travel_time_s": 1.0,
          "context_label_counts": [6, 3, 1, 0, 0, 0, 0, 0], "context_recogniser_accuracy": 0.8}
    m = run_metrics({"spec": {"total_env_steps": 100}, "evaluations": [ev],
                     "train_log": [_row(100, [1.0, 3.0])]})
    assert m["context_majority_rate"] == pytest.approx(0.6)
    assert m["context_recogniser_accuracy"] == pytest.approx(0.8)
    assert m["stability_step_reward_var"] == pytest.approx(2.0)


def test_standard_grid_warm_starts_every_run_from_one_policy_per_family() -> None:
    p = PROFILES["standard"]
    fields = p.spec_fields()
    assert len(fields) == 6 * 2 * 3 * 5 and p.seeds >= 5 and p.demands == ("medium",)
    tasks = p.pretrain_tasks()
    assert len(tasks) == 3
    by_family = {t.scenario: t.init_path() for t in tasks}
    assert all(f["init"] == by_family[f["scenario"]] for f in fields)
    assert all(not f["init"].startswith("/") for f in fields)  # relative to DIR
    b = p.budget
    evaluations = math.ceil(b.total_env_steps / b.eval_every_steps)
    assert evaluations >= 8 and b.eval_episodes == 5
    # the reference: idm on every family and shield setting, the runs' evaluation episodes
    refs = p.reference_tasks()
    assert {(r.scenario, r.shield) for r in refs} == {(s, sh) for s in p.scenarios
                                                       for sh in (True, False)}
    assert all(r.controller == "idm" and r.eval_episodes == 5 for r in refs)
    arm = p.scratch_arm()
    assert arm is not None and arm.warm_start is None
    assert set(arm.methods) == {"drarl", "rarl-ac", "mappo"}
    assert all("init" not in f for f in arm.spec_fields())
    # narrowing the methods narrows the arm; a grid without warm start has no arm
    assert p.narrowed(methods=["biac", "mappo"]).scratch_arm().methods == ("mappo",)  # type: ignore[union-attr]
    assert PROFILES["smoke"].scratch_arm() is None and not PROFILES["smoke"].pretrain_tasks()


def test_stage_tasks_are_built_from_their_fields_and_named_stably() -> None:
    task = PretrainTask("roundabout-v0", "medium", 100)
    assert RunSpec(**task.__dict__) == task
    ref = ReferenceTask("roundabout-v0", "medium", True, 5)
    assert RunSpec(**ref.__dict__) == ref
    assert ref.run_id().startswith("idm__roundabout-v0__medium__shield__")
    assert task.run_id() == PretrainTask("roundabout-v0", "medium", 100).run_id()
    assert task.run_id() != PretrainTask("roundabout-v0", "medium", 200).run_id()
    with pytest.raises(ValueError, match=r"WarmStart\.expert"):
        WarmStart(steps=10, expert="careless")


def _costs() -> dict[str, Any]:
    runs = [{"method": "mappo", "shield": sh, "setup_cpu_s": 2.0, "train_cpu_s_per_step": 0.003,
             "eval_cpu_s_per_step": 0.005} for sh in (True, False)]
    return {"startup_cpu_s": 4.0, "families": [
        {"scenario": s, "pretrain_cpu_s_per_step": 0.01, "runs": runs}
        for s in ("highway-merge-v0", "intersection-v0", "roundabout-v0")]}


def test_estimate_multiplies_out_the_measured_costs() -> None:
    p = PROFILES["standard"]
    got = estimate(p, _costs(), cores=2)
    b = p.budget
    evals = math.ceil(b.total_env_steps / b.eval_every_steps)
    per_run = 4.0 + 2.0 + b.total_env_steps * 0.003 + evals * 5 * 2100 * 0.005
    pretrain = 3 * (4.0 + p.warm_start.steps * 0.01)  # type: ignore[union-attr]
    reference = 6 * (4.0 + 5 * 2100 * 0.005)
    assert got.runs == 180 and got.tasks == 9
    assert got.cpu_s == pytest.approx(180 * per_run + pretrain + reference)
    assert got.wall_s == pytest.approx(got.cpu_s / 2)
    assert "drarl" in got.unmeasured_methods and "mappo" not in got.unmeasured_methods
    assert estimate(p, _costs(), from_scratch=True).runs == 180 + 90
    with pytest.raises(ValueError, match="no measurement of scenario"):
        estimate(p, {**_costs(), "families": []})

"""Per-run metrics against hand-computed values."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from rarl_safe.experiments.metrics import (
    METRICS,
    convergence_env_steps,
    pool,
    run_counts,
    run_metrics,
    stability_return_var,
)


def _evaluation(env_steps: int, **values: Any) -> dict[str, Any]:
    base = {
        "env_steps": env_steps, "episodes": 2, "return_mean": 0.0, "return_std": 0.0,
        "returns": [0.0, 0.0], "cost_mean": 0.0, "constraint_violation_rate": 0.0,
        "collisions_total": 0, "collisions_at_fault": 0, "vehicle_km": 1.0,
        "throughput_veh_per_h": 0.0, "mean_speed_mps": 0.0, "travel_time_s": 0.0,
        "context_accuracy": 0.0, "intervention_rate": 0.0, "fallback_steps": 0,
    }
    base.update(values)
    return base


def test_convergence_increasing_negative_returns() -> None:
    # way from -100 to -10 is 90; 90 % of it is reached at -19: first at 300 (-15).
    steps = [100, 200, 300, 400]
    assert convergence_env_steps(steps, [-100.0, -50.0, -15.0, -10.0]) == 300.0
    # exactly 90 % counts as reached
    assert convergence_env_steps(steps, [-100.0, -50.0, -19.0, -10.0]) == 300.0
    assert convergence_env_steps(steps, [-100.0, -50.0, -19.5, -10.0]) == 400.0


def test_convergence_decreasing_and_flat_and_unsorted() -> None:
    # a run that got worse: the way goes down from 10 to -10 (90 % = -8)
    assert convergence_env_steps([1, 2, 3], [10.0, -9.0, -10.0]) == 2.0
    assert convergence_env_steps([1, 2, 3], [5.0, 7.0, 5.0]) == 1.0
    # order by env steps, not by list position
    assert convergence_env_steps([300, 100, 200], [-10.0, -100.0, -12.0]) == 200.0
    assert math.isnan(convergence_env_steps([1, 2], [0.0, math.nan]))
    with pytest.raises(ValueError, match="matching"):
        convergence_env_steps([1, 2], [0.0])


def test_stability_is_sample_variance_of_the_second_half() -> None:
    steps = [250, 500, 750, 1000]
    returns = [-100.0, 1.0, 2.0, 6.0]
    # total 1000: evaluations at >= 500 -> [1, 2, 6], mean 3, ss = 4 + 1 + 9 = 14, /2 = 7
    assert stability_return_var(steps, returns, 1000) == pytest.approx(7.0)
    assert math.isnan(stability_return_var([250, 1000], [1.0, 2.0], 1000))


def test_run_metrics_from_a_result() -> None:
    result: dict[str, Any] = {
        "spec": {"total_env_steps": 400},
        "evaluations": [
            _evaluation(400, return_mean=-10.0, collisions_total=3, collisions_at_fault=1,
                        vehicle_km=4.0, episodes=2, fallback_steps=5, cost_mean=1.5,
                        throughput_veh_per_h=1800.0, context_accuracy=0.75),
            _evaluation(200, return_mean=-30.0, collisions_total=9),
        ],
        "train_log": [],
    }
    m = run_metrics(result)
    assert set(m) == set(METRICS)
    assert m["collisions_per_episode"] == 1.5  # the final evaluation, not the first listed
    assert math.isnan(m["controlled_collisions_per_episode"])  # not reported: no figure
    assert m["at_fault_collisions_per_episode"] == 0.5
    assert m["collisions_per_mvkm"] == pytest.approx(3 / 4.0 * 1e6)
    assert m["at_fault_collisions_per_mvkm"] == pytest.approx(0.25e6)
    assert m["fallback_steps_per_episode"] == 2.5
    assert m["return_final"] == -10.0
    assert m["cost_mean"] == 1.5 and m["throughput_veh_per_h"] == 1800.0
    assert m["context_accuracy"] == 0.75
    assert m["convergence_env_steps"] == 400.0  # -28 is 10 % of the way: reached only at 400
    assert m["stability_return_var"] == pytest.approx(200.0)  # var([-30, -10], ddof=1)
    result["evaluations"][0]["collisions_controlled"] = 2
    assert run_metrics(result)["controlled_collisions_per_episode"] == 1.0
    result["evaluations"][0]["vehicle_km"] = 0.0
    assert math.isnan(run_metrics(result)["collisions_per_mvkm"])


def test_pool_takes_ratios_of_sums_and_plain_means() -> None:
    def run(collisions: float, episodes: float, km: float, throughput: float) -> dict[str, float]:
        counts = {k: 0.0 for k in run_counts({"spec": {"total_env_steps": 1},
                                              "evaluations": [_evaluation(1)]})}
        counts.update(collisions_total=collisions, collisions_at_fault=collisions / 2,
                      episodes=episodes, vehicle_km=km, throughput_veh_per_h=throughput)
        return counts

    pooled = pool([run(1, 2, 1.0, 1000.0), run(5, 8, 3.0, 2000.0)])
    assert pooled["collisions_per_episode"] == pytest.approx(6 / 10)  # not mean(0.5, 0.625)
    assert pooled["collisions_per_mvkm"] == pytest.approx(6 / 4.0 * 1e6)
    assert pooled["at_fault_collisions_per_episode"] == pytest.approx(0.3)
    assert pooled["throughput_veh_per_h"] == 1500.0
    nan_one = run(0, 1, 1.0, math.nan)
    assert pool([nan_one, run(0, 1, 1.0, 10.0)])["throughput_veh_per_h"] == 10.0
    with pytest.raises(ValueError):
        pool([])
    assert np.isnan(pool([run(0, 0, 0.0, 1.0)])["collisions_per_episode"])


def test_convergence_reads_the_plateau_not_one_final_point() -> None:
    steps = [100 * k for k in range(1, 9)]
    # Plateau = mean of the last 2 of 8 evaluations = (12 + 8) / 2 = 10; 90 % of the way is 9,
    # first reached at 400. Against the final point alone (8: 7.2) it would read 300.
    returns = [0.0, 5.0, 7.5, 9.5, 10.0, 11.0, 12.0, 8.0]
    assert convergence_env_steps(steps, returns) == 400.0

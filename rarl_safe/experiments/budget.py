"""The wall time of a profile on N cores, from measured per-step costs.

``benchmarks/compare_cost.py`` measures, per scenario family, CPU-seconds per demonstration
step of the warm start, and for some methods with the shield on and off: the trainer's
construction (warm-start fit included), CPU-seconds per training step and per evaluation step,
plus a worker process's start-up. :func:`estimate` multiplies them out over a profile's grid:

* per run: start-up + construction + ``total_env_steps`` x training cost + evaluations x
  ``eval_episodes`` x evaluation steps (``(eval_warmup_s + eval_measure_s) / 0.1``) x
  evaluation cost, where the evaluations are ``ceil(total / eval_every)`` (the last one at the
  end of training; ``Trainer.after_episode`` and ``finish``);
* per warm-start task: demonstration steps x its cost, plus start-up;
* per reference task: start-up + ``eval_episodes`` x evaluation steps x the shield setting's
  evaluation cost;
* a method that was not measured takes the mean of the measured methods (same family and
  shield setting); say so where the figure is quoted;
* wall time = total CPU-seconds / cores (runs are independent single-core processes, so with
  many more runs than cores the cores stay busy), at least the longest run: a lower bound
  that perfect packing reaches; the warm-start stage (one task per family, before the grid)
  leaves a core idle when there are fewer families than cores, which is not counted.

The estimate is as good as the measurement: CPU time on the machine that measured, with its
load; a faster build (issue "Training throughput x3") divides it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from rarl_safe.experiments.profiles import Profile

SUMO_DT_S = 0.1
EVAL_WARMUP_S = 90.0  # RunSpec.eval_warmup_s
EVAL_MEASURE_S = 120.0  # RunSpec.eval_measure_s


@dataclass(frozen=True)
class Estimate:
    """What :func:`estimate` computed."""

    runs: int
    """Training runs (grid, plus the from-scratch arm when asked)."""
    tasks: int
    """Warm-start and reference tasks."""
    cpu_s: float
    """CPU-seconds of everything."""
    wall_s: float
    """Wall seconds on ``cores`` otherwise idle cores."""
    cores: int
    """Cores assumed."""
    unmeasured_methods: tuple[str, ...]
    """Methods costed as the mean of the measured ones."""


def _cost(costs: Mapping[str, Any], scenario: str, method: str, shield: bool,
          key: str) -> tuple[float, bool]:
    family = next((f for f in costs["families"] if f["scenario"] == scenario), None)
    if family is None:
        raise ValueError(f"compare_cost has no measurement of scenario {scenario!r}; "
                         f"measured: {[f['scenario'] for f in costs['families']]}")
    rows = [r for r in family["runs"] if r["shield"] == shield]
    mine = [r for r in rows if r["method"] == method]
    if not rows:
        raise ValueError(f"compare_cost has no {scenario} run with shield {shield}")
    use = mine or rows
    return sum(float(r[key]) for r in use) / len(use), bool(mine)


def _family(costs: Mapping[str, Any], scenario: str) -> Mapping[str, Any]:
    return next(f for f in costs["families"] if f["scenario"] == scenario)


def run_cpu_s(profile: Profile, costs: Mapping[str, Any], scenario: str, method: str,
              shield: bool) -> tuple[float, bool]:
    """CPU-seconds of one run of ``profile`` and whether ``method`` itself was measured."""
    b = profile.budget
    eval_steps = b.eval_episodes * (EVAL_WARMUP_S + EVAL_MEASURE_S) / SUMO_DT_S
    evaluations = math.ceil(b.total_env_steps / b.eval_every_steps)
    train, measured = _cost(costs, scenario, method, shield, "train_cpu_s_per_step")
    evaluation, _ = _cost(costs, scenario, method, shield, "eval_cpu_s_per_step")
    setup, _ = _cost(costs, scenario, method, shield, "setup_cpu_s")
    total = float(costs["startup_cpu_s"]) + setup + b.total_env_steps * train \
        + evaluations * eval_steps * evaluation
    return total, measured


def estimate(profile: Profile, costs: Mapping[str, Any], *, cores: int = 2,
             from_scratch: bool = False) -> Estimate:
    """Wall time of ``profile`` (and its from-scratch arm) on ``cores`` cores."""
    if cores < 1:
        raise ValueError(f"cores must be >= 1, got {cores}")
    startup = float(costs["startup_cpu_s"])
    cpu = 0.0
    runs = 0
    unmeasured: set[str] = set()
    per_run: list[float] = []
    arms = [profile]
    scratch = profile.scratch_arm()
    if from_scratch and scratch is not None:
        arms.append(scratch)
    for arm in arms:
        for f in arm.spec_fields():
            c, measured = run_cpu_s(arm, costs, f["scenario"], f["method"], f["shield"])
            per_run.append(c)
            runs += 1
            if not measured:
                unmeasured.add(f["method"])
    cpu += sum(per_run)
    tasks = 0
    for task in profile.pretrain_tasks():
        cpu += startup + task.steps * float(
            _family(costs, task.scenario)["pretrain_cpu_s_per_step"])
        tasks += 1
    eval_steps = (EVAL_WARMUP_S + EVAL_MEASURE_S) / SUMO_DT_S
    for ref in profile.reference_tasks():
        per_step, _ = _cost(costs, ref.scenario, "", ref.shield, "eval_cpu_s_per_step")
        cpu += startup + ref.eval_episodes * eval_steps * per_step
        tasks += 1
    return Estimate(runs=runs, tasks=tasks, cpu_s=cpu,
                    wall_s=max(cpu / cores, max(per_run, default=0.0)), cores=cores,
                    unmeasured_methods=tuple(sorted(unmeasured)))

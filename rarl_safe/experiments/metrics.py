"""Per-run metrics, computed only from a run's ``result.json`` (contract C2).

Unless a metric says otherwise it is taken from the run's *final* evaluation (the one at the
largest ``env_steps``: the trained policy, deterministic, on the fixed evaluation seeds
``eval_seed_base + k``, which are separate from the training seeds).

Definitions (``E`` evaluation episodes of the final evaluation, ``C`` all its collisions
(C2's ``collisions_total``: every contact SUMO reported, background ones between human
drivers included), ``C_f`` those with a controlled vehicle at fault, ``L`` the vehicle-km
driven by all vehicles; seed paper equation numbers in brackets):

* ``collisions_per_episode = C / E`` and ``collisions_per_mvkm = C / (L / 1e6)``, collisions
  per million vehicle-km (eq. 15), and the same two with ``C_f`` (``at_fault_*``). ``L = 0``
  gives NaN, not infinity. ``controlled_collisions_per_episode``: collisions involving a
  controlled vehicle per episode, when the evaluation reports ``collisions_controlled``
  (beyond C2; NaN otherwise).
* ``throughput_veh_per_h``: vehicles per hour past the scenario's measurement points (eq. 16).
* ``context_accuracy``: share of controlled-vehicle steps whose context (scenario-recognition)
  head output equals the ground-truth label, labels -1 skipped (eq. 17).
* ``return_final``: mean evaluation return.
* ``convergence_env_steps``: with evaluation returns ``R_0 .. R_K`` (in order of env steps,
  ``R_0`` the first evaluation) and the *plateau* ``P`` = the mean return of the last quarter
  of the learning curve (the last ``max(1, round(0.25 (K + 1)))`` evaluations: the final one
  alone for curves of up to 5 points), the env steps of the first evaluation ``k`` with
  ``(R_k - R_0) / (P - R_0) >= 0.9``: the steps needed to cover 90 % of the way from the first
  evaluation to the plateau, read off the learning curve rather than one final point. This
  reads the same for negative returns and for runs that got worse (then the way goes down);
  ``P = R_0`` gives the first evaluation's steps.
* ``stability_return_var`` (eq. 18): sample variance (ddof 1) of the evaluation mean returns
  over the second half of training (evaluations at ``env_steps >= total_env_steps / 2``); NaN
  with fewer than two such evaluations.
* ``stability_step_reward_var`` (eq. 18 as the seed defines it): the variance (ddof 1) of the
  per-agent-step rewards of the *training* episodes in the second half of training (episodes
  ending at ``env_steps >= total_env_steps / 2``), pooled over those episodes from the running
  sums each ``train_log`` row carries (``step_reward_n``, ``step_reward_sum``,
  ``step_reward_sq_sum``); NaN for results without them or with fewer than two steps.
* ``context_majority_rate``: the share of the final evaluation's labelled agent-steps whose
  true context is the most frequent one (what always answering that context scores);
  ``context_recogniser_accuracy``: the dedicated recogniser's (``rarl_safe.risk.context``)
  accuracy on the same episodes. Both beside ``context_accuracy`` so that a learned head is
  read against a trivial and a dedicated classifier; NaN when the evaluation lacks them.
* ``cost_mean``, ``constraint_violation_rate``, ``intervention_rate``, ``mean_speed_mps``,
  ``travel_time_s``: as the evaluation reports them; ``fallback_steps_per_episode``: shield
  fallback vehicle-steps per evaluation episode.

The ratio of convergence steps to the reference method's is a table figure (it needs two
runs); see :mod:`rarl_safe.experiments.tables`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

CONVERGENCE_SHARE = 0.9
PLATEAU_SHARE = 0.25  # share of the learning curve (its end) averaged as the plateau
STABILITY_FROM = 0.5  # share of total_env_steps where the "last part" of training starts

#: Raw counts summed when runs are pooled.
COUNTS = (
    "episodes", "collisions_total", "collisions_controlled", "collisions_at_fault", "vehicle_km",
    "fallback_steps",
)
#: Evaluation fields averaged (unweighted over runs) when runs are pooled.
AVERAGED = (
    "throughput_veh_per_h", "context_accuracy", "return_final", "convergence_env_steps",
    "stability_return_var", "stability_step_reward_var", "context_majority_rate",
    "context_recogniser_accuracy", "cost_mean", "constraint_violation_rate", "intervention_rate",
    "mean_speed_mps", "travel_time_s",
)


@dataclass(frozen=True)
class MetricInfo:
    """How a metric is shown."""

    label: str
    """Column header."""
    lower_is_better: bool | None
    """Direction (None: neither, e.g. a count or a speed)."""


METRICS: dict[str, MetricInfo] = {
    "collisions_per_episode": MetricInfo("collisions / episode", True),
    "controlled_collisions_per_episode": MetricInfo("AV-involved collisions / episode", True),
    "at_fault_collisions_per_episode": MetricInfo("at-fault collisions / episode", True),
    "collisions_per_mvkm": MetricInfo("collisions / 10^6 veh-km", True),
    "at_fault_collisions_per_mvkm": MetricInfo("at-fault collisions / 10^6 veh-km", True),
    "cost_mean": MetricInfo("cost / episode", True),
    "constraint_violation_rate": MetricInfo("constraint violation rate", True),
    "intervention_rate": MetricInfo("shield intervention rate", None),
    "fallback_steps_per_episode": MetricInfo("fallback steps / episode", None),
    "throughput_veh_per_h": MetricInfo("throughput [veh/h]", False),
    "mean_speed_mps": MetricInfo("mean speed [m/s]", False),
    "travel_time_s": MetricInfo("travel time [s]", True),
    "context_accuracy": MetricInfo("recognition accuracy", False),
    "context_majority_rate": MetricInfo("majority-class rate", None),
    "context_recogniser_accuracy": MetricInfo("dedicated recogniser accuracy", None),
    "return_final": MetricInfo("final return", False),
    "convergence_env_steps": MetricInfo("convergence [env steps]", True),
    "stability_return_var": MetricInfo("eval. return variance, 2nd half", True),
    "stability_step_reward_var": MetricInfo("step-reward variance, 2nd half (eq. 18)", True),
}


def _f(value: Any) -> float:
    return math.nan if value is None else float(value)


def final_evaluation(result: Mapping[str, Any]) -> Mapping[str, Any]:
    """The evaluation at the largest ``env_steps``."""
    evaluations = result.get("evaluations") or []
    if not evaluations:
        raise ValueError("result has no evaluations")
    return max(evaluations, key=lambda e: int(e["env_steps"]))


def convergence_env_steps(env_steps: Sequence[int], returns: Sequence[float]) -> float:
    """Env steps to cover ``CONVERGENCE_SHARE`` of the way from the first return to the plateau."""
    if len(env_steps) != len(returns) or not returns:
        raise ValueError(f"need matching non-empty sequences, got {len(env_steps)}/{len(returns)}")
    order = np.argsort(np.asarray(env_steps), kind="stable")
    steps = np.asarray(env_steps, dtype=float)[order]
    r = np.asarray(returns, dtype=float)[order]
    if not np.all(np.isfinite(r)):
        return math.nan
    plateau = float(r[-max(1, round(PLATEAU_SHARE * r.size)):].mean())
    way = plateau - r[0]
    if way == 0.0:
        return float(steps[0])
    covered = (r - r[0]) / way
    # The plateau's evaluations cover the whole way on average, so one of them covers at
    # least 0.9 of it: a first index always exists.
    return float(steps[int(np.argmax(covered >= CONVERGENCE_SHARE))])


def stability_return_var(
    env_steps: Sequence[int], returns: Sequence[float], total_env_steps: int
) -> float:
    """Sample variance of the returns of evaluations in the last part of training."""
    steps = np.asarray(env_steps, dtype=float)
    late = np.asarray(returns, dtype=float)[steps >= STABILITY_FROM * total_env_steps]
    if late.size < 2:
        return math.nan
    return float(np.var(late, ddof=1))


def stability_step_reward_var(
    train_log: Sequence[Mapping[str, Any]], total_env_steps: int
) -> float:
    """Variance of the per-agent-step training rewards of the episodes in the last part of
    training, pooled from each episode's running sums (count, sum, sum of squares)."""
    n = total = squares = 0.0
    for row in train_log:
        if float(row.get("env_steps", 0)) < STABILITY_FROM * total_env_steps:
            continue
        got = [_f(row.get(k)) for k in ("step_reward_n", "step_reward_sum", "step_reward_sq_sum")]
        if not all(math.isfinite(v) for v in got):
            continue
        n, total, squares = n + got[0], total + got[1], squares + got[2]
    if n < 2:
        return math.nan
    # max(0, .): the one-pass formula can round a zero variance to a tiny negative number
    return max(0.0, (squares - total * total / n) / (n - 1.0))


def _majority_rate(counts: Any) -> float:
    c = np.asarray(counts if counts is not None else [], dtype=float)
    return float(c.max() / c.sum()) if c.size and c.sum() > 0 else math.nan


def run_counts(result: Mapping[str, Any]) -> dict[str, float]:
    """The per-run values that tables pool: counts of the final evaluation and the averages."""
    final = final_evaluation(result)
    evaluations = sorted(result["evaluations"], key=lambda e: int(e["env_steps"]))
    steps = [int(e["env_steps"]) for e in evaluations]
    returns = [_f(e["return_mean"]) for e in evaluations]
    total = int(result["spec"]["total_env_steps"])
    return {
        "episodes": _f(final["episodes"]),
        "collisions_total": _f(final["collisions_total"]),
        "collisions_controlled": _f(final.get("collisions_controlled")),
        "collisions_at_fault": _f(final["collisions_at_fault"]),
        "vehicle_km": _f(final["vehicle_km"]),
        "fallback_steps": _f(final["fallback_steps"]),
        "throughput_veh_per_h": _f(final["throughput_veh_per_h"]),
        "context_accuracy": _f(final["context_accuracy"]),
        "return_final": _f(final["return_mean"]),
        "convergence_env_steps": convergence_env_steps(steps, returns),
        "stability_return_var": stability_return_var(steps, returns, total),
        "stability_step_reward_var": stability_step_reward_var(result.get("train_log") or [],
                                                               total),
        "context_majority_rate": _majority_rate(final.get("context_label_counts")),
        "context_recogniser_accuracy": _f(final.get("context_recogniser_accuracy")),
        "cost_mean": _f(final["cost_mean"]),
        "constraint_violation_rate": _f(final["constraint_violation_rate"]),
        "intervention_rate": _f(final["intervention_rate"]),
        "mean_speed_mps": _f(final["mean_speed_mps"]),
        "travel_time_s": _f(final["travel_time_s"]),
    }


def _ratio(num: float, den: float, scale: float = 1.0) -> float:
    return scale * num / den if den > 0 and math.isfinite(num) else math.nan


def pool(runs: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """Metrics of several runs taken together (one run: that run's metrics).

    Collision and fallback rates are ratios of sums (every evaluation episode and every
    vehicle-km weighs the same); the other metrics are unweighted means over the runs.
    """
    if not runs:
        raise ValueError("nothing to pool")
    sums = {k: float(sum(r[k] for r in runs)) for k in COUNTS}
    out = {
        "collisions_per_episode": _ratio(sums["collisions_total"], sums["episodes"]),
        "controlled_collisions_per_episode": _ratio(
            sums["collisions_controlled"], sums["episodes"]
        ),
        "at_fault_collisions_per_episode": _ratio(sums["collisions_at_fault"], sums["episodes"]),
        "collisions_per_mvkm": _ratio(sums["collisions_total"], sums["vehicle_km"], 1e6),
        "at_fault_collisions_per_mvkm": _ratio(
            sums["collisions_at_fault"], sums["vehicle_km"], 1e6
        ),
        "fallback_steps_per_episode": _ratio(sums["fallback_steps"], sums["episodes"]),
    }
    for key in AVERAGED:
        values = np.array([r[key] for r in runs], dtype=float)
        finite = values[np.isfinite(values)]
        out[key] = float(finite.mean()) if finite.size else math.nan
    return {k: out[k] for k in METRICS}


def run_metrics(result: Mapping[str, Any]) -> dict[str, float]:
    """The metrics of one run (``METRICS`` keys)."""
    return pool([run_counts(result)])

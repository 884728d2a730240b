"""Run settings calibrated from measurements: the per-family, per-demand cost limits and the
length of an evaluation episode (docs/learners/rewards.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def calibrated_cost_limit(scenario: str, demand: str) -> float | None:
    """The per-agent episode cost limit calibrated from what ``idm`` accrues
    (benchmarks/learner_calibration.py; docs/learners/rewards.md); None when the scenario's
    family or the demand has no entry (the toy task)."""
    from rarl_safe.learners.common.config import read_toml
    from rarl_safe.learners.toy import TOY_SCENARIO

    if scenario == TOY_SCENARIO:
        return None
    from scenarios.registry import get_spec

    path = Path(__file__).parent / "configs" / "limits" / "cost_limits.toml"
    if not path.exists():
        return None
    table = read_toml(path)
    got = table.get(get_spec(scenario).family, {}).get(demand)
    return None if got is None else float(got)


def eval_episode_s(spec: Any) -> float:
    """Length of an evaluation episode: warm-up + measurement (SUMO), the training length
    on the toy task."""
    from rarl_safe.learners.toy import TOY_SCENARIO

    return spec.episode_s if spec.scenario == TOY_SCENARIO else (
        spec.eval_warmup_s + spec.eval_measure_s)

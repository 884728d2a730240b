"""The seed's claims on synthetic results with known answers: each verdict is reached, the
effect is computed against the mean of the baselines paired by seed, and the README holds it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rarl_safe.experiments.claims import (
    CLAIMS,
    INCONCLUSIVE,
    REFUTED,
    REPRODUCED,
    Claim,
    check_claims,
    verdict,
)
from rarl_safe.experiments.metrics import AVERAGED, COUNTS
from rarl_safe.experiments.readme import smallest_holm_p, write_readme
from rarl_safe.experiments.stats import Estimate
from rarl_safe.experiments.tables import RunRecord

FAMILY = "intersection-v0"
BASELINES = ("mappo-l", "macpo", "biac", "mappo")
COLLISIONS = Claim("c", "30 % fewer collisions", "collisions_per_episode", True, 0.30, FAMILY)


def _record(method: str, seed: int, collisions: float, *, scenario: str = FAMILY,
            shield: bool = True, throughput: float = 1000.0) -> RunRecord:
    values = {k: 1.0 for k in (*COUNTS, *AVERAGED)}
    values.update(collisions_total=collisions, collisions_at_fault=0.0, episodes=1.0,
                  throughput_veh_per_h=throughput)
    return RunRecord(f"{method}-{scenario}-{shield}-{seed}", method, scenario, "medium", shield,
                     seed, values)


def _grid(rarl: list[float], baseline: list[float]) -> list[RunRecord]:
    """drarl with the given per-seed collisions, every baseline with ``baseline``."""
    out = [_record("drarl", s, c) for s, c in enumerate(rarl)]
    out += [_record(b, s, c) for b in BASELINES for s, c in enumerate(baseline)]
    return out


def _only(records: list[RunRecord], claim: Claim = COLLISIONS):  # type: ignore[no-untyped-def]
    got = check_claims(records, np.random.default_rng(0), n_boot=500, claims=[claim])
    assert [(r.method, r.shield) for r in got] == [("drarl", True)]
    return got[0]


def test_reproduced_when_the_interval_lies_beyond_the_claim() -> None:
    # 50 % fewer in every seed: the interval is exactly [0.5, 0.5] >= 0.3
    r = _only(_grid([5.0, 5.0, 5.0, 5.0, 5.0], [10.0] * 5))
    assert r.effect.value == pytest.approx(0.5)
    assert r.effect.low == pytest.approx(0.5) and r.effect.n == 5
    assert r.verdict == REPRODUCED
    assert r.value == pytest.approx(5.0) and r.baseline_value == pytest.approx(10.0)


def test_refuted_when_the_interval_lies_short_of_the_claim() -> None:
    # 10 % fewer, or worse: the whole interval is below 0.3
    r = _only(_grid([9.0, 10.0, 11.0, 9.0, 10.0], [10.0] * 5))
    assert r.effect.high < 0.3
    assert r.verdict == REFUTED


def test_inconclusive_when_the_interval_spans_the_claim() -> None:
    # seeds from 90 % fewer to 100 % more: an interval over 0.3
    r = _only(_grid([1.0, 20.0, 1.0, 20.0, 1.0], [10.0] * 5))
    assert r.effect.low < 0.3 < r.effect.high
    assert r.verdict == INCONCLUSIVE


def test_few_seeds_or_a_zero_baseline_decide_nothing() -> None:
    assert _only(_grid([1.0], [10.0])).verdict == INCONCLUSIVE  # no interval
    # four seeds, all 90 % fewer: a (degenerate) interval beyond the claim, but too few seeds
    few = _only(_grid([1.0] * 4, [10.0] * 4))
    assert few.effect.low == pytest.approx(0.9) and few.verdict == INCONCLUSIVE
    r = _only(_grid([0.0, 0.0], [0.0, 0.0]))
    assert math.isnan(r.effect.value) and r.verdict == INCONCLUSIVE


def test_baselines_are_averaged_per_seed_and_claims_read_their_family() -> None:
    # baselines 8, 10, 12, 14 -> mean 11; drarl 5.5 -> 50 % fewer; another family is ignored
    records = [_record("drarl", s, 5.5) for s in range(5)]
    records += [_record(b, s, c) for b, c in zip(BASELINES, (8.0, 10.0, 12.0, 14.0),
                                                 strict=True) for s in range(5)]
    records += [_record("drarl", s, 100.0, scenario="roundabout-v0") for s in range(5)]
    r = _only(records)
    assert r.effect.value == pytest.approx(0.5)


def test_higher_claims_read_as_increases_over_the_macro_average() -> None:
    thr = next(c for c in CLAIMS if c.key == "throughput")
    records = [_record("drarl", s, 1.0, throughput=1300.0) for s in range(5)]
    records += [_record(b, s, 1.0, throughput=1000.0) for b in BASELINES for s in range(5)]
    r = _only(records, thr)
    assert r.effect.value == pytest.approx(0.3)  # +30 % >= +18 %
    assert r.verdict == REPRODUCED


@pytest.mark.parametrize(("low", "high", "claimed", "expected"), [
    (0.3, 0.5, 0.3, REPRODUCED),  # at the claimed effect counts
    (0.0, 0.5, 0.0, INCONCLUSIVE),  # "lower": 0 itself is no evidence of lower
    (0.01, 0.5, 0.0, REPRODUCED),
    (-0.5, -0.01, 0.0, REFUTED),
    (math.nan, math.nan, 0.3, INCONCLUSIVE),
    (0.5, 0.6, 0.3, REPRODUCED),
])
def test_verdict_rule(low: float, high: float, claimed: float, expected: str) -> None:
    assert verdict(Estimate(0.0, low, high, 5), claimed) == expected


def test_smallest_holm_p_is_the_power_statement_of_the_docs() -> None:
    assert smallest_holm_p(6, 16) == pytest.approx(16 * 2 / 64)  # quick: 0.5, never significant
    assert smallest_holm_p(15, 16) < 0.05  # standard: 15 pairs (Monte Carlo beyond 14)
    assert math.isnan(smallest_holm_p(1, 16))


def test_readme_states_verdicts_and_what_the_run_can_conclude(tmp_path: Path) -> None:
    records = _grid([5.0] * 5, [10.0] * 5)
    records += [_record(m, s, 10.0, shield=False) for m in ("drarl", *BASELINES)
                for s in range(5)]
    results = {r.run_id: {"spec": {"total_env_steps": 100, "eval_every_steps": 50,
                                   "eval_episodes": 5}, "git_revision": "abc", "wall_s": 1.0}
               for r in records}
    text = write_readme(tmp_path, records, results, n_boot=200).read_text()
    assert "| 30 % fewer collisions on intersections than the baselines | drarl | on | 5 |" in text
    assert "**reproduced**" in text and "**refuted**" in text  # shield on: 50 %; off: 0 %
    assert "docs/results/standard" in text  # not the standard profile: says where to look
    assert "no difference between methods can be significant" in text  # 5 pairs, 8 rows
    # the shield halves drarl's intersection collisions: 5 - 10 = -5 per episode (macro over
    # one family), in the "What came out" table
    line = next(ln for ln in text.splitlines() if ln.startswith("| drarl | -5"))
    assert line


def test_readme_compares_the_warm_start_with_the_scratch_arm(tmp_path: Path) -> None:
    warm = [_record("mappo", s, 2.0) for s in range(3)]
    cold = [_record("mappo", s, 5.0) for s in range(3)]
    results = {r.run_id: {"spec": {"total_env_steps": 100, "eval_every_steps": 50,
                                   "eval_episodes": 1}, "git_revision": "abc", "wall_s": 1.0}
               for r in warm}
    text = write_readme(tmp_path, warm, results, scratch=cold, n_boot=200).read_text()
    assert "## What the warm start changes" in text
    # warm minus scratch: collisions per episode 2 - 5 = -3 in every seed
    section = text.split("## What the warm start changes", 1)[1]
    row = next(ln for ln in section.splitlines() if ln.startswith("| mappo + shield | "))
    assert row.split(" | ")[2] == "-3 [-3, -3]"  # after the variant and the return

"""Paired tests, Holm, effect sizes and IQM against closed forms, scipy and constructed data."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from rarl_safe.experiments.inference import (
    cohens_dz,
    holm,
    iqm,
    iqm_bootstrap,
    paired_differences,
    rank_biserial,
    sign_flip_test,
    t_interval,
    wilcoxon_p,
)
from rarl_safe.experiments.metrics import AVERAGED, COUNTS
from rarl_safe.experiments.paired import iqm_table, paired_comparisons, write_paired_tests
from rarl_safe.experiments.tables import RunRecord


def test_sign_flip_exact_counts_patterns() -> None:
    rng = np.random.default_rng(0)
    # Five positive differences: only all-plus and all-minus reach |mean| = 3.
    assert sign_flip_test(np.array([1.0, 2, 3, 4, 5]), rng) == pytest.approx(2 / 32)
    # Differences that cancel: every pattern is at least as extreme as mean 0.
    assert sign_flip_test(np.array([1.0, -1.0, 2.0, -2.0]), rng) == 1.0
    assert sign_flip_test(np.zeros(6), rng) == 1.0
    assert math.isnan(sign_flip_test(np.array([3.0]), rng))


def test_sign_flip_monte_carlo_is_close_to_the_normal_approximation() -> None:
    rng = np.random.default_rng(1)
    d = rng.normal(0.5, 1.0, size=40)
    p = sign_flip_test(d, rng, n_resamples=20_000)
    z = d.mean() / (np.sqrt(np.sum(d ** 2)) / d.size)  # permutation variance of the mean
    assert p == pytest.approx(2 * stats.norm.sf(abs(z)), abs=0.02)
    assert p > 0.0


def test_holm_step_down_and_nan() -> None:
    adjusted = holm([0.01, 0.04, 0.03, math.nan])
    np.testing.assert_allclose(adjusted[:3], [0.03, 0.06, 0.06])
    assert math.isnan(adjusted[3])
    assert holm([0.5, 0.9]).max() <= 1.0


def test_wilcoxon_matches_scipy_and_drops_zeros() -> None:
    d = np.array([1.5, -0.5, 2.0, 3.0, 0.0, 2.5, -1.0])
    assert wilcoxon_p(d) == pytest.approx(stats.wilcoxon(d[d != 0]).pvalue)
    assert wilcoxon_p(np.zeros(4)) == 1.0


def test_effect_sizes() -> None:
    d = np.array([1.0, 2.0, 3.0])
    assert cohens_dz(d) == pytest.approx(2.0 / 1.0)
    assert rank_biserial(d) == 1.0
    assert rank_biserial(-d) == -1.0
    # W+ = rank(1)+rank(3) = 1+3, W- = rank(2) = 2 -> (4 - 2) / 6
    assert rank_biserial(np.array([1.0, -2.0, 3.0])) == pytest.approx(2 / 6)


def test_t_interval_and_iqm() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    est = t_interval(x)
    half = stats.t.ppf(0.975, 4) * x.std(ddof=1) / math.sqrt(5)
    assert (est.value, est.low, est.high, est.n) == pytest.approx((3.0, 3 - half, 3 + half, 5))
    assert math.isnan(t_interval([2.0]).low)
    # The middle half of 1..8 is 3..6; one wild seed does not move it.
    assert iqm(np.arange(1.0, 9.0)) == pytest.approx(4.5)
    assert iqm([1.0, 2, 3, 4, 5, 6, 7, 1e9]) == pytest.approx(4.5)
    boot = iqm_bootstrap(np.arange(1.0, 9.0), np.random.default_rng(0))
    assert boot.low <= boot.value <= boot.high


def test_paired_differences_drop_nonfinite_pairs() -> None:
    np.testing.assert_array_equal(paired_differences([1.0, math.nan, 3.0], [0.5, 1.0, 1.0]),
                                  [0.5, 2.0])
    with pytest.raises(ValueError, match="equal 1-d shapes"):
        paired_differences([1.0], [1.0, 2.0])


def _record(method: str, shield: bool, scenario: str, seed: int, collisions: float,
            throughput: float) -> RunRecord:
    values = {k: 1.0 for k in (*COUNTS, *AVERAGED)}
    values.update(collisions_total=collisions, collisions_at_fault=collisions, episodes=5.0,
                  throughput_veh_per_h=throughput)
    return RunRecord(f"{method}-{shield}-{scenario}-{seed}", method, scenario, "medium",
                     shield, seed, values)


def test_paired_comparisons_find_a_real_difference_and_not_a_fake_one(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    records = []
    for seed in range(5):
        for scen in ("highway", "intersection", "roundabout"):
            noise = rng.normal(0, 1.0)
            # rarl-ac: clearly fewer collisions; the same throughput up to noise.
            records.append(_record("rarl-ac", False, scen, seed, 2.0 + 0.1 * noise, 1000 + noise))
            records.append(_record("mappo", False, scen, seed, 10.0 + 0.1 * noise,
                                   1000 + rng.normal(0, 1.0)))
    rows = paired_comparisons(records, np.random.default_rng(3), n_boot=200,
                              metrics=("at_fault_collisions_per_episode", "throughput_veh_per_h"))
    by_metric = {r.metric: r for r in rows}
    safety = by_metric["at_fault_collisions_per_episode"]
    assert (safety.method, safety.baseline, safety.n_pairs) == ("rarl-ac", "mappo", 15)
    assert safety.mean_difference.value == pytest.approx(-8.0 / 5.0)  # per episode
    assert safety.significant and safety.verdict() == "better"
    assert safety.relative_difference == pytest.approx(-0.8, abs=0.01)
    assert not by_metric["throughput_veh_per_h"].significant
    assert by_metric["throughput_veh_per_h"].verdict() == "n.s."

    iqms = iqm_table(records, np.random.default_rng(4), n_boot=200)
    assert iqms[("rarl-ac", False)]["at_fault_collisions_per_episode"].value == pytest.approx(
        0.4, abs=0.05)
    files = write_paired_tests(rows, iqms, tmp_path, "note")
    assert all(f.exists() for f in files)
    with open(tmp_path / "paired_tests.csv") as fh:
        parsed = list(csv.DictReader(fh))
    assert {r["verdict"] for r in parsed} == {"better", "n.s."}
    assert "Holm" in (tmp_path / "paired_tests.md").read_text()

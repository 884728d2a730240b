"""The seeded bootstrap against hand-computed and exactly enumerated values."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from rarl_safe.experiments.stats import bootstrap_mean, bootstrap_paired, ratio, reduction


def test_one_seed_has_no_interval() -> None:
    est = bootstrap_mean(np.array([2.5]), np.random.default_rng(0))
    assert est.value == 2.5 and est.n == 1
    assert math.isnan(est.low) and math.isnan(est.high)
    empty = bootstrap_mean(np.array([math.nan]), np.random.default_rng(0))
    assert empty.n == 0 and math.isnan(empty.value)


def test_constant_and_two_point_samples() -> None:
    rng = np.random.default_rng(1)
    est = bootstrap_mean(np.array([3.0, 3.0, 3.0]), rng)
    assert (est.value, est.low, est.high) == (3.0, 3.0, 3.0)
    # two seeds a, b: resampled means a, (a+b)/2, b with probability 1/4, 1/2, 1/4, so the
    # 2.5 % and 97.5 % quantiles are a and b
    est = bootstrap_mean(np.array([1.0, 5.0]), rng)
    assert est.value == 3.0 and est.low == 1.0 and est.high == 5.0


def test_interval_matches_the_exact_bootstrap_distribution() -> None:
    x = np.array([0.0, 1.0, 4.0])
    # all 27 equally likely resamples of three seeds
    means = np.array([x[list(idx)].mean() for idx in itertools.product(range(3), repeat=3)])
    means.sort()
    cdf = np.arange(1, 28) / 27

    def quantile(q: float) -> float:
        return float(means[np.searchsorted(cdf, q)])

    est = bootstrap_mean(x, np.random.default_rng(2), n_boot=200_000)
    assert est.value == pytest.approx(5 / 3)
    # the exact 2.5 % quantile is 0 (1/27 = 3.7 % of mass), the 97.5 % one 4
    assert quantile(0.025) == 0.0 and quantile(0.975) == 4.0
    assert est.low == pytest.approx(quantile(0.025), abs=1e-9)
    assert est.high == pytest.approx(quantile(0.975), abs=1e-9)


def test_bootstrap_is_seeded() -> None:
    x = np.random.default_rng(5).normal(size=7)
    a = bootstrap_mean(x, np.random.default_rng(11))
    b = bootstrap_mean(x, np.random.default_rng(11))
    c = bootstrap_mean(x, np.random.default_rng(12))
    assert a == b
    assert (a.low, a.high) != (c.low, c.high)


def test_paired_reduction_and_ratio() -> None:
    rng = np.random.default_rng(0)
    method = np.array([1.0, 2.0, math.nan])
    ref = np.array([4.0, 4.0, 4.0])
    est = bootstrap_paired(method, ref, reduction, rng)
    assert est.n == 2  # the NaN seed is dropped with its partner
    assert est.value == pytest.approx(1 - 1.5 / 4)
    # resampled pairs: mean(method) in {1, 1.5, 2}, ref always 4 -> reductions 0.75..0.5
    assert est.low == pytest.approx(0.5) and est.high == pytest.approx(0.75)
    assert bootstrap_paired(np.array([6.0]), np.array([3.0]), ratio, rng).value == 2.0
    # a reference with no collisions gives no relative figure, not an infinite one
    assert math.isnan(bootstrap_paired(np.array([1.0]), np.array([0.0]), reduction, rng).value)
    with pytest.raises(ValueError, match="same shape"):
        bootstrap_paired(np.zeros(2), np.zeros(3), ratio, rng)

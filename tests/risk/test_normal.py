"""The particle filter's standard normals (``kernels.normal``: a ziggurat on the generator's
raw words) are N(0, 1): moments, the whole distribution, the tail beyond the base layer and
every layer's share; seeded; the chunked drawing continues a draw cut short exactly."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest
from scipy import stats

import rarl_safe.risk.kernels.normal as normal
from rarl_safe.risk.kernels.normal import EDGES, TAIL_START, standard_normal_into, tail_draw

N_DRAWS = 2_000_000


@pytest.fixture(scope="module")
def draws() -> np.ndarray:
    return standard_normal_into(np.random.default_rng(20261213), np.empty(N_DRAWS))


def test_moments(draws: np.ndarray) -> None:
    """Mean, variance, skewness and excess kurtosis within 4.5 standard errors of N(0, 1)."""
    n = draws.size
    assert abs(draws.mean()) < 4.5 / math.sqrt(n)
    assert abs(draws.var() - 1.0) < 4.5 * math.sqrt(2.0 / n)
    assert abs(stats.skew(draws)) < 4.5 * math.sqrt(6.0 / n)
    assert abs(stats.kurtosis(draws)) < 4.5 * math.sqrt(24.0 / n)


def test_distribution_and_tail(draws: np.ndarray) -> None:
    """Kolmogorov-Smirnov against N(0, 1), and a chi-square over bins at the layer edges
    (each layer's rectangle, wedge and the tail beyond ``r`` get their share): a wrong table
    entry or wedge test shows in these bins first."""
    assert stats.kstest(draws, "norm").pvalue > 1e-3
    edges = np.concatenate([-EDGES[1:], EDGES[1:-1][::-1]])  # -r ... 0 ... r (x_256 = 0 once)
    edges = np.concatenate([[-np.inf], edges, [np.inf]])
    counts = np.histogram(draws, bins=edges)[0]
    expected = np.diff(stats.norm.cdf(edges)) * draws.size
    chi2 = float(((counts - expected) ** 2 / expected).sum())
    assert stats.chi2.sf(chi2, counts.size - 1) > 1e-3
    tail = np.count_nonzero(np.abs(draws) > TAIL_START)
    want = draws.size * 2.0 * stats.norm.sf(TAIL_START)
    assert abs(tail - want) < 5.0 * math.sqrt(want)
    assert np.abs(draws).max() > TAIL_START  # the tail branch ran


def test_tail_draws_are_the_truncated_normal() -> None:
    """The tail routine alone, from plenty of words: beyond ``r`` its draws follow the normal
    conditioned on exceeding ``r`` (an accepted exponential excess without the rejection test
    would not)."""
    raw = np.random.default_rng(5).bit_generator.random_raw(200_000).view(np.uint32)
    got: list[float] = []
    p = 0
    while len(got) < 60_000:
        x, p = tail_draw(raw, p, TAIL_START)
        assert p > 0
        got.append(x)
    tail = stats.truncnorm(TAIL_START, np.inf)
    assert min(got) > TAIL_START
    assert stats.kstest(np.array(got), tail.cdf).pvalue > 1e-3
    assert tail_draw(raw[:1], 0, TAIL_START)[1] == -1  # out of words: said, not guessed


def test_seeded_and_same_stream_per_size() -> None:
    a = standard_normal_into(np.random.default_rng(3), np.empty(5000))
    b = standard_normal_into(np.random.default_rng(3), np.empty(5000))
    np.testing.assert_array_equal(a, b)
    c = standard_normal_into(np.random.default_rng(4), np.empty(5000))
    assert not np.array_equal(a, c)


def test_cut_draws_continue_in_a_new_chunk(monkeypatch: pytest.MonkeyPatch) -> None:
    """Chunks far too small for the draws (one word short of every entry): the fill goes on
    with fresh words and still gives N(0, 1) (a draw cut short is redrawn whole)."""
    calls = []
    real = np.random.PCG64.random_raw

    class Short:
        def __init__(self, bits: np.random.BitGenerator) -> None:
            self.bits = bits

        def random_raw(self, size: int) -> np.ndarray:
            calls.append(size)
            return real(self.bits, max(size // 8, 1))

    rng = np.random.default_rng(9)
    monkeypatch.setattr(normal, "_bits", lambda g: Short(g.bit_generator))
    out = standard_normal_into(rng, np.empty(200_000))
    assert len(calls) > 10 and np.isfinite(out).all()
    assert stats.kstest(out, "norm").pvalue > 1e-3


@pytest.mark.parametrize("bad", [np.empty((4, 4)), np.empty(8, dtype=np.float32),
                                 np.empty(16)[::2]])
def test_bad_buffer_is_named(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="out must be a 1-d C-contiguous float64 array"):
        standard_normal_into(np.random.default_rng(0), bad)


def test_particle_filter_agrees_in_distribution_with_numpy_normals() -> None:
    """End to end: over 40 seeds, the particle member's posterior means with these normals and
    with ``rng.standard_normal`` agree step by step and vehicle by vehicle within 4 standard
    errors of their difference (only the source of the normals differs)."""
    from rarl_safe.risk import EnsembleConfig, RiskConfig, RiskEstimator, load_default_params
    from tests.risk.test_fast_path import scene_sequence

    params = load_default_params()
    scenes = scene_sequence(12, 15, seed=12)
    every = RiskConfig(ensemble=EnsembleConfig(update_unweighted_members=True))

    def means(seed: int, numpy_normals: bool) -> np.ndarray:
        est = RiskEstimator(params, np.random.default_rng(seed), every)
        pf = est.particle
        if numpy_normals:
            def draw(ids: Sequence[str]) -> np.ndarray:
                if ids is not pf.ids and tuple(ids) != pf.ids:
                    pf.follow(ids)
                pf.rng.standard_normal(out=pf._noise)
                return pf._noise
            setattr(pf, "draw", draw)  # noqa: B010 (a method replaced on one instance)
        return np.concatenate([est.update(s).members["particle"].mean for s in scenes])

    ours = np.array([means(s, False) for s in range(40)])
    theirs = np.array([means(s, True) for s in range(40)])
    se = np.sqrt((ours.var(axis=0) + theirs.var(axis=0)) / 40.0)
    z = np.abs(ours.mean(axis=0) - theirs.mean(axis=0)) / np.maximum(se, 1e-12)
    assert z.max() < 4.0

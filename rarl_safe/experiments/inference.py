"""Paired significance tests, multiplicity correction, effect sizes and robust aggregates.

What a reviewer asks of a comparison over a handful of seeds:

* **Paired tests.** A method and a baseline trained on the same seed and scenario family form
  one pair; the test statistic is the mean of the paired differences ``d = x - y``.
  :func:`sign_flip_test` is the paired permutation test (under H0 each difference is
  symmetric about 0, so its sign is exchangeable); it enumerates all ``2^n`` sign patterns
  when that is at most ``n_resamples`` (exact), else draws them from the seeded generator.
  :func:`wilcoxon_p` is the Wilcoxon signed-rank test (scipy; exact for small ``n``).
* **Multiplicity.** :func:`holm` is Holm's step-down correction (Holm 1979, Scand. J.
  Statist. 6: 65-70): it controls the family-wise error rate without assuming independence.
* **Effect sizes.** :func:`cohens_dz` (mean difference over the standard deviation of the
  differences) and :func:`rank_biserial` (matched-pairs rank-biserial correlation, Kerby
  2014, in [-1, 1]), beside the mean difference and its bootstrap interval.
* **Aggregates.** :func:`t_interval` (Student t interval of a mean) and :func:`iqm` (the
  interquartile mean, Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice":
  the mean of the middle 50 % of the values, robust to one outlying seed).

Non-finite values are dropped pairwise and never silently counted; fewer than two pairs give a
NaN p-value (no test), never a fake 1.0 or 0.0.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike
from scipy import stats as _scipy_stats

from rarl_safe.experiments.stats import LEVEL, Estimate

#: Largest number of sign patterns enumerated exactly (2^14); more are sampled.
EXACT_MAX_PATTERNS = 1 << 14


def paired_differences(x: ArrayLike, y: ArrayLike) -> np.ndarray:
    """``x - y`` over the pairs where both are finite (``x[i]`` pairs with ``y[i]``)."""
    a = np.asarray(x, dtype=float)
    b = np.asarray(y, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"paired values need equal 1-d shapes, got {a.shape} and {b.shape}")
    keep = np.isfinite(a) & np.isfinite(b)
    return a[keep] - b[keep]


def sign_flip_test(
    diffs: np.ndarray, rng: np.random.Generator, *, n_resamples: int = 20_000
) -> float:
    """Two-sided p-value of the paired permutation (sign-flip) test of ``mean(diffs) = 0``.

    Exact (all ``2^n`` sign patterns) when ``2^n <= n_resamples``; otherwise Monte Carlo with
    the observed pattern counted once (so p is never 0). All-zero differences give p = 1.
    """
    d = np.asarray(diffs, dtype=float)
    n = d.size
    if n < 2:
        return math.nan
    observed = abs(d.mean())
    scale = max(float(np.abs(d).max()), 1e-300)
    tol = 1e-12 * scale  # ties with the observed statistic count as at least as extreme
    if (1 << n) <= min(n_resamples, EXACT_MAX_PATTERNS):
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
        means = np.abs(signs @ d) / n
        return float(np.mean(means >= observed - tol))
    signs = rng.choice(np.array([1.0, -1.0]), size=(n_resamples, n))
    means = np.abs(signs @ d) / n
    return float((1 + np.sum(means >= observed - tol)) / (n_resamples + 1))


def wilcoxon_p(diffs: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value (zero differences dropped, Wilcoxon's method)."""
    d = np.asarray(diffs, dtype=float)
    nonzero = d[d != 0.0]
    if d.size < 2:
        return math.nan
    if nonzero.size == 0:
        return 1.0
    return float(_scipy_stats.wilcoxon(nonzero, alternative="two-sided").pvalue)


def holm(pvalues: Sequence[float]) -> np.ndarray:
    """Holm-adjusted p-values (same order as given); NaN entries stay NaN and are not counted."""
    p = np.asarray(pvalues, dtype=float)
    out = np.full(p.shape, math.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = idx.size
    if m == 0:
        return out
    order = idx[np.argsort(p[idx], kind="stable")]
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * float(p[i])))
        out[i] = running
    return out


def cohens_dz(diffs: np.ndarray) -> float:
    """Mean paired difference over its sample standard deviation (NaN if undefined)."""
    d = np.asarray(diffs, dtype=float)
    if d.size < 2:
        return math.nan
    sd = float(d.std(ddof=1))
    if sd == 0.0:
        return math.nan if float(d.mean()) == 0.0 else math.copysign(math.inf, float(d.mean()))
    return float(d.mean()) / sd


def rank_biserial(diffs: np.ndarray) -> float:
    """Matched-pairs rank-biserial correlation ``(W+ - W-) / (W+ + W-)`` (zeros dropped)."""
    d = np.asarray(diffs, dtype=float)
    d = d[d != 0.0]
    if d.size == 0:
        return math.nan
    ranks = _scipy_stats.rankdata(np.abs(d))
    positive = float(ranks[d > 0].sum())
    negative = float(ranks[d < 0].sum())
    return (positive - negative) / (positive + negative)


def t_interval(values: ArrayLike, *, level: float = LEVEL) -> Estimate:
    """Mean of the finite values with a Student t interval (NaN bounds with fewer than two)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    mean = float(x.mean())
    if x.size < 2:
        return Estimate(mean, math.nan, math.nan, 1)
    half = float(_scipy_stats.t.ppf(0.5 + level / 2.0, x.size - 1)) * float(
        x.std(ddof=1)) / math.sqrt(x.size)
    return Estimate(mean, mean - half, mean + half, int(x.size))


def iqm(values: ArrayLike) -> float:
    """Interquartile mean: the mean of the middle 50 % (25 % trimmed from each end)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return math.nan
    return float(_scipy_stats.trim_mean(x, 0.25))


def iqm_bootstrap(
    values: ArrayLike, rng: np.random.Generator, *, n_boot: int = 2000,
    level: float = LEVEL,
) -> Estimate:
    """:func:`iqm` with a percentile bootstrap interval over the values."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    point = iqm(x)
    if x.size < 2:
        return Estimate(point, math.nan, math.nan, 1)
    samples = _scipy_stats.trim_mean(x[rng.integers(0, x.size, size=(n_boot, x.size))],
                                     0.25, axis=1)
    alpha = (1.0 - level) / 2.0
    low, high = np.quantile(samples, [alpha, 1.0 - alpha])
    return Estimate(point, float(low), float(high), int(x.size))

"""Seeded percentile bootstrap over seeds, for means and for figures relative to a reference.

The unit of resampling is the training seed: every table figure is first computed per seed
(pooling that seed's runs), then the seeds are resampled with replacement. Relative figures
(reductions, ratios) pair a method's seed ``s`` with the reference's seed ``s`` (same
scenarios, demands and evaluation episodes), so one resample draws seed indices once for both.
With fewer than two seeds there is no interval: the bounds are NaN, never a fake ``[x, x]``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

N_BOOT = 2000
LEVEL = 0.95


@dataclass(frozen=True)
class Estimate:
    """A figure with its bootstrap confidence interval."""

    value: float
    low: float
    high: float
    n: int
    """Seeds behind the figure."""


def _percentiles(samples: np.ndarray, level: float) -> tuple[float, float]:
    finite = samples[np.isfinite(samples)]
    if finite.size == 0:
        return math.nan, math.nan
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(finite, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def bootstrap_mean(
    values: np.ndarray, rng: np.random.Generator, *, n_boot: int = N_BOOT, level: float = LEVEL
) -> Estimate:
    """Mean of the finite ``values`` with a percentile bootstrap interval."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    if x.size < 2:
        return Estimate(float(x.mean()), math.nan, math.nan, int(x.size))
    idx = rng.integers(0, x.size, size=(n_boot, x.size))
    lo, hi = _percentiles(x[idx].mean(axis=1), level)
    return Estimate(float(x.mean()), lo, hi, int(x.size))


def bootstrap_paired(
    values: np.ndarray,
    reference: np.ndarray,
    statistic: Callable[[np.ndarray, np.ndarray], np.ndarray],
    rng: np.random.Generator,
    *,
    n_boot: int = N_BOOT,
    level: float = LEVEL,
) -> Estimate:
    """``statistic(mean of values, mean of reference)`` with a paired bootstrap interval.

    ``values[i]`` and ``reference[i]`` belong to the same seed; pairs with a non-finite member
    are left out. ``statistic`` works elementwise on arrays of means.
    """
    x = np.asarray(values, dtype=float)
    y = np.asarray(reference, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"paired values need the same shape, got {x.shape} and {y.shape}")
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    if x.size == 0:
        return Estimate(math.nan, math.nan, math.nan, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        point = float(statistic(np.array([x.mean()]), np.array([y.mean()]))[0])
        if not math.isfinite(point):
            point = math.nan
        if x.size < 2:
            return Estimate(point, math.nan, math.nan, int(x.size))
        idx = rng.integers(0, x.size, size=(n_boot, x.size))
        samples = statistic(x[idx].mean(axis=1), y[idx].mean(axis=1))
    lo, hi = _percentiles(samples, level)
    return Estimate(point, lo, hi, int(x.size))


def reduction(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Relative reduction against the reference: ``1 - value / reference`` (0.3 = 30 % fewer)."""
    return np.where(reference > 0, 1.0 - values / np.where(reference > 0, reference, 1.0), np.nan)


def ratio(values: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``value / reference`` (NaN where the reference is not positive)."""
    return np.where(reference > 0, values / np.where(reference > 0, reference, 1.0), np.nan)

"""Scores of probabilistic predictions of binary labels, in plain numpy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _pair(scores: ArrayLike, labels: ArrayLike) -> tuple[FloatArray, FloatArray]:
    s = np.asarray(scores, dtype=float).ravel()
    y = np.asarray(labels, dtype=float).ravel()
    if s.shape != y.shape:
        raise ValueError(f"scores and labels must have the same size, got {s.size} and {y.size}")
    if not np.isin(y, (0.0, 1.0)).all():
        raise ValueError("labels must be 0 or 1")
    if not np.isfinite(s).all():
        raise ValueError(f"scores[{int(np.flatnonzero(~np.isfinite(s))[0])}] is not finite")
    return s, y


def average_ranks(values: FloatArray) -> FloatArray:
    """1-based ranks with ties sharing their average rank."""
    order = np.argsort(values, kind="stable")
    sorted_vals = values[order]
    starts = np.flatnonzero(np.concatenate([[True], sorted_vals[1:] != sorted_vals[:-1]]))
    ends = np.concatenate([starts[1:], [values.size]])
    mean_rank = 0.5 * (starts + ends + 1)  # ranks start+1 .. end, averaged
    group = np.repeat(np.arange(starts.size), ends - starts)
    ranks = np.empty(values.size)
    ranks[order] = mean_rank[group]
    return ranks


def auroc(scores: ArrayLike, labels: ArrayLike) -> float:
    """Area under the ROC curve (Mann-Whitney U / (n1 n0)); ties count one half."""
    s, y = _pair(scores, labels)
    n1 = float(y.sum())
    n0 = float(y.size - n1)
    if n1 == 0.0 or n0 == 0.0:
        raise ValueError("AUROC needs both labels")
    rank_sum = float(average_ranks(s)[y == 1.0].sum())
    return (rank_sum - n1 * (n1 + 1.0) / 2.0) / (n1 * n0)


def brier(probabilities: ArrayLike, labels: ArrayLike) -> float:
    """Mean squared difference between probability and label."""
    p, y = _pair(probabilities, labels)
    return float(np.mean((p - y) ** 2))


@dataclass(frozen=True)
class Reliability:
    """Reliability-diagram data over equal-width bins of the predicted probability."""

    bin_edges: FloatArray
    """(B + 1,) edges, 0 to 1."""
    mean_predicted: FloatArray
    """(B,) mean prediction per bin (nan where empty)."""
    observed_rate: FloatArray
    """(B,) share of positive labels per bin (nan where empty)."""
    count: NDArray[np.int64]
    """(B,) samples per bin."""


def reliability(probabilities: ArrayLike, labels: ArrayLike, n_bins: int = 10) -> Reliability:
    """Bins ``[k/B, (k+1)/B)``, the last one closed at 1."""
    p, y = _pair(probabilities, labels)
    if ((p < 0.0) | (p > 1.0)).any():
        raise ValueError("probabilities must lie in [0, 1]")
    edges = np.linspace(0.0, 1.0, n_bins + 1)
    which = np.minimum((p * n_bins).astype(np.int64), n_bins - 1)
    count = np.bincount(which, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.bincount(which, weights=p, minlength=n_bins) / count
        rate = np.bincount(which, weights=y, minlength=n_bins) / count
    return Reliability(bin_edges=edges, mean_predicted=mean_p, observed_rate=rate,
                       count=count.astype(np.int64))


def ece(probabilities: ArrayLike, labels: ArrayLike, n_bins: int = 10) -> float:
    """Expected calibration error: sum over bins of (share of samples) * |rate - mean p|."""
    rel = reliability(probabilities, labels, n_bins)
    filled = rel.count > 0
    gaps = np.abs(rel.observed_rate[filled] - rel.mean_predicted[filled])
    return float((rel.count[filled] * gaps).sum() / rel.count.sum())

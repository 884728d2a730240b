"""Posterior summaries per vehicle, the ensemble, and validation of feature input."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from statistics import NormalDist

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import STATISTICS, EnsembleConfig

FloatArray = NDArray[np.float64]

MODEL_NAMES: tuple[str, ...] = ("particle", "kalman", "logistic")


@dataclass(frozen=True)
class ModelEstimate:
    """One model's posterior over each vehicle's risk in [0, 1]."""

    mean: FloatArray
    """(N,) posterior mean."""
    variance: FloatArray
    """(N,) posterior variance."""
    upper_quantile: FloatArray
    """(N,) upper quantile at the configured level."""


@dataclass(frozen=True)
class RiskEstimate:
    """The ensemble's posterior per vehicle, and each member's, aligned with ``ids``."""

    ids: tuple[str, ...]
    mean: FloatArray
    """(N,) ensemble posterior mean."""
    variance: FloatArray
    """(N,) variance of the ensemble mixture."""
    upper_quantile: FloatArray
    """(N,) weighted average of the members' upper quantiles."""
    members: dict[str, ModelEstimate] = field(default_factory=dict)
    """The member models' estimates by name (:data:`MODEL_NAMES`)."""
    shield_statistic: str = "upper_quantile"
    """Which statistic :meth:`for_shield` returns."""

    def statistic(self, name: str) -> FloatArray:
        """(N,) "mean" or "upper_quantile"."""
        if name not in STATISTICS:
            raise ValueError(f"unknown statistic {name!r}; choose one of {STATISTICS}")
        return np.asarray(getattr(self, name))

    def for_shield(self) -> FloatArray:
        """(N,) the risk the shield should take (``EnsembleConfig.shield_statistic``)."""
        return self.statistic(self.shield_statistic)


_new = object.__new__


def model_estimate(mean: FloatArray, variance: FloatArray,
                   upper_quantile: FloatArray) -> ModelEstimate:
    """``ModelEstimate(mean, variance, upper_quantile)`` for the estimator's per-step path: the
    frozen dataclass's ``__init__`` sets each field through ``object.__setattr__`` (~1 us per
    object at 20 vehicles, a few per step); the fields go into the instance dict directly (the
    class has no ``__post_init__``, so the object is the same)."""
    est = _new(ModelEstimate)
    fields = est.__dict__
    fields["mean"] = mean
    fields["variance"] = variance
    fields["upper_quantile"] = upper_quantile
    return est


def risk_estimate(ids: tuple[str, ...], mean: FloatArray, variance: FloatArray,
                  upper_quantile: FloatArray, members: dict[str, ModelEstimate],
                  shield_statistic: str) -> RiskEstimate:
    """``RiskEstimate(...)`` as :func:`model_estimate` (``shield_statistic`` must be one of
    ``STATISTICS``: the callers pass a validated config's)."""
    est = _new(RiskEstimate)
    fields = est.__dict__
    fields["ids"] = ids
    fields["mean"] = mean
    fields["variance"] = variance
    fields["upper_quantile"] = upper_quantile
    fields["members"] = members
    fields["shield_statistic"] = shield_statistic
    return est


def member_buffer(out: FloatArray | None, n: int) -> FloatArray:
    """The (3, N) array a member writes its mean, variance and upper quantile into: ``out``
    when given (its shape checked: the compiled kernels do not check bounds), else a new one."""
    if out is None:
        return np.empty((3, n))
    if out.shape != (3, n):
        raise ValueError(f"out must have shape (3, {n}), got {out.shape}")
    return out


def combine(ids: Sequence[str], members: dict[str, ModelEstimate],
            cfg: EnsembleConfig, fitted_weights: FloatArray | None = None) -> RiskEstimate:
    """Average the members with ``cfg.weights`` (or, when None, ``fitted_weights``, else
    equal weights): the mean and variance of their mixture (the variance at most ``p (1 - p)``,
    the most any distribution on [0, 1] with mean ``p`` can have), and the weighted average
    of their quantiles (a mixture's own quantile would need every member's CDF; averaging
    quantiles is the usual cheap bound-respecting substitute)."""
    chosen = cfg.weights if cfg.weights is not None else fitted_weights
    weights = np.asarray(chosen if chosen is not None else np.ones(3), dtype=float)
    weights = weights / weights.sum()
    mean = sum(w * members[m].mean for w, m in zip(weights, MODEL_NAMES, strict=True))
    second = sum(w * (members[m].variance + members[m].mean ** 2)
                 for w, m in zip(weights, MODEL_NAMES, strict=True))
    upper = sum(w * members[m].upper_quantile for w, m in zip(weights, MODEL_NAMES, strict=True))
    mean_arr = np.clip(np.asarray(mean, dtype=float), 0.0, 1.0)
    var_arr = np.maximum(np.asarray(second, dtype=float) - mean_arr**2, 0.0)
    var_arr = np.minimum(var_arr, mean_arr * (1.0 - mean_arr))  # a risk lies in [0, 1]
    return RiskEstimate(ids=tuple(ids), mean=mean_arr, variance=var_arr,
                        upper_quantile=np.clip(np.asarray(upper, dtype=float), 0.0, 1.0),
                        members=dict(members), shield_statistic=cfg.shield_statistic)


def combine_weighted(ids: tuple[str, ...], members: Sequence[ModelEstimate | None],
                     weights: FloatArray, cfg: EnsembleConfig) -> RiskEstimate:
    """:func:`combine` with the normalised ``weights`` given and the three members in
    :data:`MODEL_NAMES` order (None = not run: weight 0): one stacked pass, the same sums in
    the same order. ``members`` of the result holds the members that ran."""
    n = len(ids)
    stacked = np.zeros((len(MODEL_NAMES), 3, n))  # [member]: mean, mean^2 + variance, upper
    ran: dict[str, ModelEstimate] = {}
    for k, est in enumerate(members):
        if est is not None:
            ran[MODEL_NAMES[k]] = est
            row = stacked[k]
            row[0], row[2] = est.mean, est.upper_quantile
            np.multiply(est.mean, est.mean, out=row[1])
            row[1] += est.variance
    stacked *= weights[:, None, None]
    total = stacked[0] + stacked[1]
    total += stacked[2]
    ends = total[::2]  # the mean and the upper quantile, clipped to [0, 1] together
    np.maximum(ends, 0.0, out=ends)
    np.minimum(ends, 1.0, out=ends)
    mean = total[0]
    var = total[1] - mean * mean
    np.maximum(var, 0.0, out=var)
    np.minimum(var, mean * (1.0 - mean), out=var)  # a risk lies in [0, 1]: Bhatia-Davis
    return RiskEstimate(ids=ids, mean=mean, variance=var, upper_quantile=total[2], members=ran,
                        shield_statistic=cfg.shield_statistic)


def check_features(ids: Sequence[str], features: FloatArray,
                   names: Sequence[str], ids_checked: bool = False) -> FloatArray:
    """Validate an (N, F) feature array; ``ValueError`` names the entry, vehicle and feature."""
    arr = np.asarray(features, dtype=float)
    if arr.ndim != 2 or arr.shape != (len(ids), len(names)):
        raise ValueError(f"features must have shape ({len(ids)}, {len(names)}) = (vehicles, "
                         f"features), got {arr.shape}")
    if not math.isfinite(float(np.add.reduce(arr, axis=None))):  # else: all entries finite
        bad = ~np.isfinite(arr)
        if bad.any():
            i, j = (int(k) for k in np.argwhere(bad)[0])
            raise ValueError(f"features[{i}, {j}] = {arr[i, j]} (vehicle '{ids[i]}', feature "
                             f"'{names[j]}') must be finite")
    if not ids_checked and len(set(ids)) != len(ids):
        seen: dict[str, int] = {}
        for i, vid in enumerate(ids):
            if vid in seen:
                raise ValueError(f"ids[{i}] = '{vid}' repeats ids[{seen[vid]}]")
            seen[vid] = i
    return arr


def normal_quantile(level: float) -> float:
    """Standard normal quantile (stdlib, so importing needs no scipy)."""
    return NormalDist().inv_cdf(level)

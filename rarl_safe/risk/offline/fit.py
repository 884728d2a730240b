"""Fitting the likelihood (LDA + tempering), Kalman and logistic models from labelled data.

Rows of ``features`` are (vehicle, step) samples, ``labels`` their future-conflict labels.
The LDA class statistics and the logistic regression are fitted on a training split; the
likelihood's tempering and the logistic model's Platt recalibration on a held-out calibration
split, so that calibration is not judged on the data the models memorised.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.logistic import fit_logistic, with_intercept
from rarl_safe.risk.params import RiskParams

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def _check(features: FloatArray, labels: NDArray[np.generic], names: Sequence[str]) -> None:
    if features.ndim != 2 or features.shape[1] != len(names):
        raise ValueError(f"features must have shape (samples, {len(names)}), "
                         f"got {features.shape}")
    if labels.shape != (features.shape[0],):
        raise ValueError(f"labels must have shape ({features.shape[0]},), got {labels.shape}")
    bad = ~np.isfinite(features)
    if bad.any():
        i, j = (int(k) for k in np.argwhere(bad)[0])
        raise ValueError(f"features[{i}, {j}] ('{names[j]}') = {features[i, j]} must be finite")
    bad_label = ~np.isin(labels, (0, 1))
    if bad_label.any():
        i = int(np.flatnonzero(bad_label)[0])
        raise ValueError(f"labels[{i}] = {labels[i]} must be 0 or 1")


def _needs_both(labels: FloatArray, split: str) -> None:
    if labels.size == 0 or labels.min() == labels.max():
        raise ValueError(f"the {split} split needs samples of both labels "
                         f"(has {labels.size} samples, {int(labels.sum())} positive)")


def fit_params(features: FloatArray, labels: NDArray[np.generic], names: Sequence[str],
               rng: np.random.Generator, *, calibration: BoolArray | None = None,
               calibration_share: float = 0.3, ridge: float = 1e-3, l2: float = 1e-3,
               source: str = "") -> RiskParams:
    """Fit every model; ``calibration`` marks the held-out rows (default: a random
    ``calibration_share`` of them drawn with ``rng``; pass whole rollouts to avoid leakage
    between neighbouring steps)."""
    x = np.asarray(features, dtype=float)
    y_all = np.asarray(labels)
    _check(x, y_all, names)
    y = y_all.astype(float)
    held = (rng.random(x.shape[0]) < calibration_share if calibration is None
            else np.asarray(calibration, dtype=bool))
    x_train, y_train, x_cal, y_cal = x[~held], y[~held], x[held], y[held]
    _needs_both(y_train, "training")
    _needs_both(y_cal, "calibration")
    mean = x_train.mean(axis=0)
    std = x_train.std(axis=0)
    std = np.where(std > 1e-12, std, 1.0)  # a constant feature carries no information
    z_train, z_cal = (x_train - mean) / std, (x_cal - mean) / std
    positive = y_train == 1.0
    class_means = np.stack([z_train[~positive].mean(axis=0), z_train[positive].mean(axis=0)])
    centred = z_train - class_means[positive.astype(int)]
    f = x.shape[1]
    covariance = centred.T @ centred / max(z_train.shape[0] - 2, 1) + ridge * np.eye(f)
    base_rate = float(np.clip(y_train.mean(), 1e-6, 1.0 - 1e-6))
    coef, coef_cov = fit_logistic(with_intercept(z_train), y_train, l2=l2)
    untempered = RiskParams(
        feature_names=tuple(names), feature_mean=mean, feature_std=std, base_rate=base_rate,
        class_means=class_means, pooled_covariance=covariance, llr_scale=1.0, llr_bias=0.0,
        logistic_coef=coef, logistic_covariance=coef_cov, platt_scale=1.0, platt_bias=0.0,
        n_samples=int(x.shape[0]), source=source)
    # Tempering: P(y | x) = sigmoid(b + beta * llr) on held-out data; the likelihood ratio then
    # carries b - logit(base_rate) so that, at the prior mean, the filter reproduces it.
    llr = untempered.log_likelihood_ratio(z_cal)
    (b, beta), _ = fit_logistic(with_intercept(llr[:, None]), y_cal, l2=0.0)
    logit_cal = with_intercept(z_cal) @ coef
    (platt_b, platt_a), _ = fit_logistic(with_intercept(logit_cal[:, None]), y_cal, l2=0.0)
    prior_logit = float(np.log(base_rate / (1.0 - base_rate)))
    return RiskParams(
        feature_names=tuple(names), feature_mean=mean, feature_std=std, base_rate=base_rate,
        class_means=class_means, pooled_covariance=covariance, llr_scale=float(beta),
        llr_bias=float(b) - prior_logit, logistic_coef=coef, logistic_covariance=coef_cov,
        platt_scale=float(platt_a), platt_bias=float(platt_b), n_samples=int(x.shape[0]),
        source=source)

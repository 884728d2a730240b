"""Calibration of the filters on whole sequences, member calibration maps, stacking weights.

The LDA likelihood and the logistic model are fitted per sample (``fit.py``). A filter
that multiplies one such likelihood per 10 Hz step treats strongly autocorrelated features
as independent evidence and grows overconfident. On the validation rollouts, run step by step
as online, this module fits (docs/risk.md, section "Calibration"):

1. each filter's evidence weight ``alpha`` (the likelihood enters as ``p(x | r)^alpha``) by
   a grid search for the least Brier score after step 2;
2. per member a calibration map ``p -> sigmoid(a logit(p) + b)`` (Platt; increasing, so it
   maps quantiles to quantiles; applied every step by :mod:`rarl_safe.risk.calibration`);
3. the ensemble's weights on the simplex, by least Brier score of the weighted average of the
   calibrated members (stacking).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.calibration import apply_map, clipped_logit
from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.estimate import MODEL_NAMES
from rarl_safe.risk.kalman import KalmanRisk
from rarl_safe.risk.logistic import fit_logistic, logistic_estimate, with_intercept
from rarl_safe.risk.params import RiskParams
from rarl_safe.risk.particle import ParticleFilter

if TYPE_CHECKING:
    from rarl_safe.risk.offline.collect import Rollout

FloatArray = NDArray[np.float64]
ALPHA_GRID: tuple[float, ...] = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


def fit_map(p: FloatArray, y: FloatArray) -> tuple[float, float]:
    """Platt map ``(a, b)`` of held-out predictions ``p`` to labels ``y`` (a > 0 enforced:
    a non-increasing map would reverse the ranking, so it falls back to a constant-free
    identity slope)."""
    (b, a), _ = fit_logistic(with_intercept(clipped_logit(p)[:, None]), y, l2=0.0)
    return (float(a), float(b)) if a > 1e-3 else (1e-3, float(b))


def brier_of(p: FloatArray, y: FloatArray) -> float:
    return float(np.mean((p - y) ** 2))


def stack_weights(members: FloatArray, y: FloatArray, step: float = 0.02) -> FloatArray:
    """(M,) weights on the simplex minimising the Brier score of ``members @ w`` ((S, M)
    calibrated predictions), by exhaustive search on a grid of the given step (M = 3)."""
    gram = members.T @ members / y.size
    cross = members.T @ y / y.size
    ticks = np.round(np.arange(0.0, 1.0 + 1e-9, step), 10)
    grid = np.array([(a, b, 1.0 - a - b) for a in ticks for b in ticks if a + b <= 1.0 + 1e-9])
    grid[:, 2] = np.maximum(grid[:, 2], 0.0)
    loss = np.einsum("gi,ij,gj->g", grid, gram, grid) - 2.0 * grid @ cross
    return np.asarray(grid[int(np.argmin(loss))], dtype=float)


def member_sequences(runs: Sequence[Rollout], params: RiskParams, cfg: RiskConfig,
                     particle_alpha: float, kalman_alpha: float,
                     seed: int = 0) -> dict[str, FloatArray]:
    """Uncalibrated posterior means of every member at the valid samples of ``runs``, with the
    filters run step by step (each rollout from a fresh state, filters seeded ``seed + k``)."""
    out: dict[str, list[FloatArray]] = {name: [] for name in MODEL_NAMES}
    quantile = cfg.ensemble.quantile
    for k, run in enumerate(runs):
        pf = ParticleFilter(cfg.particle, params.base_rate, quantile,
                            np.random.default_rng(seed + k), particle_alpha)
        kf = KalmanRisk(cfg.kalman, params, quantile, kalman_alpha)
        arr = {name: np.zeros(run.present.shape) for name in MODEL_NAMES}
        for t in range(run.present.shape[0]):
            ids, cols = run.step_ids(t)
            z = params.standardise(run.features[t, cols])
            arr["particle"][t, cols] = pf.update(ids, params.log_likelihood_ratio(z)).mean
            arr["kalman"][t, cols] = kf.update(ids, z).mean
            arr["logistic"][t, cols] = logistic_estimate(params, z, quantile).mean
        for name in MODEL_NAMES:
            out[name].append(arr[name][run.valid])
    return {name: np.concatenate(parts) for name, parts in out.items()}


def fit_sequence_calibration(runs: Sequence[Rollout], params: RiskParams, cfg: RiskConfig,
                             alphas: Sequence[float] = ALPHA_GRID,
                             ) -> tuple[RiskParams, dict[str, object]]:
    """Evidence weights, member maps and stacking weights fitted on the validation ``runs``;
    returns the new parameters and a report of the search (Brier per alpha)."""
    y = np.concatenate([r.labels[r.valid] for r in runs]).astype(float)
    search: dict[str, dict[float, float]] = {"particle": {}, "kalman": {}}
    best: dict[str, tuple[float, float, float, FloatArray]] = {}
    logistic: FloatArray = np.zeros(0)
    for alpha in alphas:
        seq = member_sequences(runs, params, cfg, alpha, alpha)
        logistic = seq["logistic"]
        for name in ("particle", "kalman"):
            a, b = fit_map(seq[name], y)
            calibrated = apply_map(seq[name], a, b)
            score = brier_of(calibrated, y)
            search[name][alpha] = score
            if name not in best or score < best[name][0]:
                best[name] = (score, a, b, calibrated)
    maps = np.array([[best["particle"][1], best["particle"][2]],
                     [best["kalman"][1], best["kalman"][2]], [1.0, 0.0]])
    stacked = np.stack([best["particle"][3], best["kalman"][3], logistic], axis=1)
    weights = stack_weights(stacked, y)
    alpha_pf = min(search["particle"], key=search["particle"].__getitem__)
    alpha_kf = min(search["kalman"], key=search["kalman"].__getitem__)
    fitted = replace(params, particle_evidence_weight=float(alpha_pf),
                     kalman_evidence_weight=float(alpha_kf), member_calibration=maps,
                     ensemble_weights=weights)
    report: dict[str, object] = {
        "validation_samples": int(y.size),
        "brier_by_alpha": {name: {str(a): s for a, s in v.items()} for name, v in search.items()},
        "validation_brier": {"particle": best["particle"][0], "kalman": best["kalman"][0],
                             "logistic": brier_of(logistic, y),
                             "ensemble": brier_of(stacked @ weights, y)},
        "ensemble_weights": weights.tolist(), "member_calibration": maps.tolist()}
    return fitted, report

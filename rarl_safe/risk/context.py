"""Recogniser of each vehicle's traffic context (issue 4, section 3; docs/risk.md).

A multinomial logistic regression on an additive, piecewise-constant basis of the observable
features of :mod:`rarl_safe.risk.context_features`: every feature is cut at fixed,
physically meaningful edges (below) and one-hot encoded, plus the standardised raw value, so
the logit of each context is a sum of step functions of the features. Trained on the SUMO
bridge's ground-truth labels of the controlled vehicles (``fit_context``); the fitted weights
ship as ``rarl_safe/risk/data/context_params.json``. Numpy only at run time; fitting uses
scipy's L-BFGS, imported when it runs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.context_features import (
    CONTEXT_FEATURE_NAMES,
    CONTEXT_NAMES,
    ContextFeatureTracker,
)
from rarl_safe.risk.scene import RiskScene, check_scene

FloatArray = NDArray[np.float64]
CONTEXT_PARAMS_FILE = "context_params.json"
_GAPS = (5.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 80.0, 100.0, 149.0)
#: Bin edges per feature, in the order of CONTEXT_FEATURE_NAMES.
BIN_EDGES: tuple[tuple[float, ...], ...] = (
    (0.1, 1.0, 2.0, 4.0, 6.0, 8.0, 10.0, 13.0, 16.0, 20.0, 25.0),  # speed
    (-4.0, -2.0, -1.0, -0.3, 0.3, 1.0, 2.0),  # accel
    (-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 9.9),  # leader headway
    _GAPS, _GAPS, _GAPS, _GAPS, _GAPS, _GAPS,  # leader, light, pedestrian, yield, lane end, other
    (0.5, 1.0, 1.5, 1.9, 2.1, 3.0, 5.0, 9.9),  # since lane change
    (0.01, 0.02, 0.05, 0.1, 0.2, 0.5),  # yaw rate
    (0.5, 1.5, 2.5, 3.5),  # lateral neighbours
    (0.5, 1.5, 2.5),  # lane index
    _GAPS,  # conflict point
    (0.5, 1.5, 2.5, 4.5),  # conflict foes
    (0.5,),  # in junction
    _GAPS,  # lane remaining
)
EDGES_BY_NAME: dict[str, tuple[float, ...]] = dict(
    zip(CONTEXT_FEATURE_NAMES, BIN_EDGES, strict=True))


def design(features: FloatArray, mean: FloatArray, std: FloatArray,
           names: tuple[str, ...] = CONTEXT_FEATURE_NAMES) -> FloatArray:
    """(S, P) basis: intercept, standardised features, one-hot bins of every feature
    (``features`` has one column per entry of ``names``)."""
    x = np.asarray(features, dtype=float)
    blocks = [np.ones((x.shape[0], 1)), (x - mean) / std]
    for j, name in enumerate(names):
        edges = EDGES_BY_NAME[name]
        which = np.searchsorted(np.asarray(edges), x[:, j], side="right")
        blocks.append(np.eye(len(edges) + 1)[which])
    return np.concatenate(blocks, axis=1)


def n_basis(names: tuple[str, ...]) -> int:
    """Number of basis functions of :func:`design` for the features ``names``."""
    return 1 + len(names) + sum(len(EDGES_BY_NAME[n]) + 1 for n in names)


def softmax(logits: FloatArray) -> FloatArray:
    shifted = logits - logits.max(axis=1, keepdims=True)
    e = np.exp(shifted)
    return np.asarray(e / e.sum(axis=1, keepdims=True))


@dataclass(frozen=True)
class ContextParams:
    """Fitted recogniser."""

    feature_mean: FloatArray
    feature_std: FloatArray
    weights: FloatArray
    """(P, 8) weights of the basis per context."""
    source: str
    feature_names: tuple[str, ...] = CONTEXT_FEATURE_NAMES
    """The features the recogniser reads (a subset of :data:`CONTEXT_FEATURE_NAMES`, in its
    order: recognisers fitted before the junction features read the first 13)."""
    _columns: NDArray[np.int64] = field(init=False, repr=False, compare=False)
    _scorer: _Scorer = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        unknown = [n for n in self.feature_names if n not in EDGES_BY_NAME]
        if unknown:
            raise ValueError(f"ContextParams.feature_names has unknown features {unknown}; "
                             f"known: {CONTEXT_FEATURE_NAMES}")
        columns = np.array([CONTEXT_FEATURE_NAMES.index(n) for n in self.feature_names])
        object.__setattr__(self, "_columns", columns)
        object.__setattr__(self, "_scorer", _Scorer(self))

    def probabilities(self, features: FloatArray) -> FloatArray:
        """(N, 8) probability of each context (order :data:`CONTEXT_NAMES`); ``features`` has
        the tracker's columns (:data:`CONTEXT_FEATURE_NAMES`) or exactly ``feature_names``."""
        x = np.asarray(features, dtype=float)
        names = self.feature_names
        if x.ndim == 2 and x.shape[1] == len(CONTEXT_FEATURE_NAMES) != len(names):
            x = x[:, self._columns]
        elif x.ndim != 2 or x.shape[1] != len(names):
            raise ValueError(f"context features must have shape (N, {len(names)}) or (N, "
                             f"{len(CONTEXT_FEATURE_NAMES)}), got {x.shape}")
        if not np.isfinite(x).all():
            i, j = (int(k) for k in np.argwhere(~np.isfinite(x))[0])
            raise ValueError(f"context features[{i}, {j}] ('{names[j]}') must be finite")
        return softmax(self._scorer.logits(x))

    def predict(self, features: FloatArray) -> NDArray[np.int64]:
        """(N,) most probable context index."""
        return np.asarray(np.argmax(self.probabilities(features), axis=1), dtype=np.int64)

    def save(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({
            "feature_names": list(self.feature_names), "classes": list(CONTEXT_NAMES),
            "bin_edges": [list(EDGES_BY_NAME[n]) for n in self.feature_names],
            "feature_mean": self.feature_mean.tolist(),
            "feature_std": self.feature_std.tolist(), "weights": self.weights.tolist(),
            "source": self.source}, indent=1))

    @classmethod
    def from_json_dict(cls, data: dict[str, Any]) -> ContextParams:
        names = tuple(data.get("feature_names", ()))
        if (any(n not in EDGES_BY_NAME for n in names)
                or list(names) != [n for n in CONTEXT_FEATURE_NAMES if n in names]
                or tuple(data.get("classes", ())) != CONTEXT_NAMES
                or [tuple(e) for e in data.get("bin_edges", [])]
                != [EDGES_BY_NAME[n] for n in names]):
            raise ValueError("context parameters do not match this version's features, "
                             "classes or bins: refit them "
                             "(python -m rarl_safe.risk.offline.evaluate --refit)")
        weights = np.asarray(data["weights"], dtype=float)
        size = n_basis(names)
        if weights.shape != (size, len(CONTEXT_NAMES)) or not np.isfinite(weights).all():
            raise ValueError(f"context weights must be finite with shape "
                             f"({size}, {len(CONTEXT_NAMES)}), got {weights.shape}")
        return cls(np.asarray(data["feature_mean"], dtype=float),
                   np.asarray(data["feature_std"], dtype=float), weights, str(data["source"]),
                   names)


class _Scorer:
    """``design(x) @ weights`` without building the one-hot basis: the bin of every feature
    from one comparison with a padded edge table, the bins' weight rows gathered and summed,
    the standardisation folded into the linear weights (equal up to rounding: at tens of
    vehicles per step the cost is the number of numpy calls, about 60 for :func:`design`)."""

    def __init__(self, params: ContextParams) -> None:
        names, weights = params.feature_names, params.weights
        c = len(names)
        widest = max((len(EDGES_BY_NAME[n]) for n in names), default=0)
        self.edges = np.full((1, c, widest), np.inf)
        starts = []
        row = 1 + c
        for j, name in enumerate(names):
            edges = EDGES_BY_NAME[name]
            self.edges[0, j, :len(edges)] = edges
            starts.append(row)
            row += len(edges) + 1
        self.starts = np.asarray(starts, dtype=np.int64)
        linear = weights[1:1 + c] / params.feature_std[:, None]
        self.linear = linear
        self.intercept = weights[0] - params.feature_mean @ linear
        self.weights = weights

    def logits(self, x: FloatArray) -> FloatArray:
        """(N, 8) logits of the (N, C) finite features ``x``."""
        rows = np.count_nonzero(self.edges <= x[:, :, None], axis=2)  # searchsorted "right"
        rows += self.starts
        out = x @ self.linear
        out += self.intercept
        out += self.weights[rows].sum(axis=1)
        return np.asarray(out)


def load_default_context_params() -> ContextParams:
    """The recogniser shipped with the package (fitted on SUMO rollouts)."""
    text = resources.files("rarl_safe.risk").joinpath("data", CONTEXT_PARAMS_FILE)
    if not text.is_file():
        raise FileNotFoundError(f"no shipped context recogniser at rarl_safe/risk/data/"
                                f"{CONTEXT_PARAMS_FILE}: python -m rarl_safe.risk.offline.evaluate "
                                "--refit")
    return ContextParams.from_json_dict(json.loads(text.read_text()))


def fit_context(features: FloatArray, labels: NDArray[np.integer[Any]],
                rng: np.random.Generator, *, l2: float = 1e-4, max_samples: int = 80_000,
                source: str = "",
                feature_names: tuple[str, ...] = CONTEXT_FEATURE_NAMES) -> ContextParams:
    """Maximum-penalised-likelihood fit on (S, C) features (one column per entry of
    ``feature_names``) and (S,) labels in 0..7 (a random subsample of ``max_samples`` rows
    drawn with ``rng`` keeps memory bounded)."""
    from scipy.optimize import minimize

    x = np.asarray(features, dtype=float)
    y = np.asarray(labels, dtype=np.int64)
    if x.ndim != 2 or x.shape[1] != len(feature_names):
        raise ValueError(f"context features must have shape (S, {len(feature_names)}) for "
                         f"feature_names {feature_names}, got {x.shape}")
    if x.shape[0] != y.shape[0] or ((y < 0) | (y >= len(CONTEXT_NAMES))).any():
        raise ValueError("context labels must be one per row and lie in 0..7")
    if x.shape[0] > max_samples:
        keep = rng.choice(x.shape[0], max_samples, replace=False)
        x, y = x[keep], y[keep]
    mean, std = x.mean(axis=0), x.std(axis=0)
    std = np.where(std > 1e-12, std, 1.0)
    basis = design(x, mean, std, feature_names)
    onehot = np.eye(len(CONTEXT_NAMES))[y]
    n, p = basis.shape
    k = len(CONTEXT_NAMES)

    def loss(flat: FloatArray) -> tuple[float, FloatArray]:
        w = flat.reshape(p, k)
        logits = basis @ w
        log_norm = np.log(np.exp(logits - logits.max(axis=1, keepdims=True)).sum(axis=1)) \
            + logits.max(axis=1)
        value = float((log_norm - (logits * onehot).sum(axis=1)).sum() / n
                      + 0.5 * l2 * (w[1:] ** 2).sum())
        grad = basis.T @ (softmax(logits) - onehot) / n
        grad[1:] += l2 * w[1:]
        return value, grad.ravel()

    res = minimize(loss, np.zeros(p * k), jac=True, method="L-BFGS-B",
                   options={"maxiter": 300})
    return ContextParams(mean, std, np.asarray(res.x).reshape(p, k), source, feature_names)


def confusion(true: NDArray[np.integer[Any]], pred: NDArray[np.integer[Any]]) -> NDArray[np.int64]:
    """(8, 8) counts, rows = true context, columns = recognised."""
    k = len(CONTEXT_NAMES)
    return np.bincount(np.asarray(true) * k + np.asarray(pred), minlength=k * k).reshape(k, k)


class ContextRecogniser:
    """Online recognition: keeps the per-vehicle history the features need."""

    def __init__(self, params: ContextParams | None = None, dt_s: float = 0.1) -> None:
        self.params = params or load_default_context_params()
        self.tracker = ContextFeatureTracker(dt_s)

    def update(self, scene: RiskScene) -> FloatArray:
        """(N, 8) context probabilities of every vehicle in ``scene`` (call once per step)."""
        return self.params.probabilities(self.tracker.extract(check_scene(scene), scene))

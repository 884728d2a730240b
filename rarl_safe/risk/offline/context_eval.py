"""Training and scoring the context recogniser on labelled SUMO rollouts (``risk-eval``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.context import ContextParams, confusion, fit_context
from rarl_safe.risk.context_features import (
    CONTEXT_FEATURE_NAMES,
    CONTEXT_NAMES,
    LEGACY_CONTEXT_FEATURE_NAMES,
)
from rarl_safe.risk.offline.collect import Rollout

FloatArray = NDArray[np.float64]


def rollout_feature_names(run: Rollout) -> tuple[str, ...]:
    """The context features a rollout recorded (rollouts cached before the junction features
    hold the first 13)."""
    width = run.context_features.shape[-1]
    for names in (CONTEXT_FEATURE_NAMES, LEGACY_CONTEXT_FEATURE_NAMES):
        if width == len(names):
            return names
    raise ValueError(f"rollout {run.name} has {width} context features; this version "
                     f"knows {len(CONTEXT_FEATURE_NAMES)} ({CONTEXT_FEATURE_NAMES})")


def context_samples(runs: Sequence[Rollout], names: tuple[str, ...] | None = None,
                    ) -> tuple[FloatArray, NDArray[np.int64]]:
    """(S, C) context features ``names`` (default: all that every rollout recorded) and (S,)
    labels of the controlled vehicles' steps."""
    if names is None:
        names = context_feature_names(runs)
    blocks = []
    for r in runs:
        have = rollout_feature_names(r)
        missing = [n for n in names if n not in have]
        if missing:
            raise ValueError(f"rollout {r.name} lacks the context features {missing}: "
                             f"collect it again (without the old --cache)")
        blocks.append(r.context_features[r.context >= 0][:, [have.index(n) for n in names]])
    return (np.concatenate(blocks),
            np.concatenate([r.context[r.context >= 0] for r in runs]).astype(np.int64))


def _scores(params: ContextParams, runs: Sequence[Rollout]) -> dict[str, Any]:
    x, y = context_samples(runs, params.feature_names)
    pred = params.predict(x)
    matrix = confusion(y, pred)
    support = matrix.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        recall = np.diag(matrix) / support
    return {"accuracy": float((pred == y).mean()), "samples": int(y.size),
            "majority_class_accuracy": float(support.max() / support.sum()),
            "recall": {n: (None if not np.isfinite(v) else float(v))
                       for n, v in zip(CONTEXT_NAMES, recall, strict=True)},
            "support": dict(zip(CONTEXT_NAMES, support.tolist(), strict=True)),
            "confusion": matrix.tolist()}


def context_metrics(train: Sequence[Rollout], test: Sequence[Rollout], families: Sequence[str],
                    source: str, names: tuple[str, ...] | None = None,
                    ) -> tuple[ContextParams, dict[str, Any]]:
    """Fit on every ``train`` rollout (features ``names``, default: all recorded); accuracy and
    the confusion matrix (rows = true context, columns = recognised, order ``classes``) on
    ``test``, overall and per scenario family."""
    x, y = context_samples(train, names)
    chosen = names if names is not None else context_feature_names(train)
    params = fit_context(x, y, np.random.default_rng(0), source=f"context labels, {source}",
                         feature_names=chosen)
    overall = _scores(params, test)
    by_family = {fam: _scores(params, [r for r in test if r.name.startswith(fam)])
                 for fam in families}
    return params, {**overall, "classes": list(CONTEXT_NAMES), "features": list(chosen),
                    "train_samples": int(y.size),
                    "accuracy_by_family": {f: m["accuracy"] for f, m in by_family.items()},
                    "by_family": by_family}


def context_feature_names(runs: Sequence[Rollout]) -> tuple[str, ...]:
    """The context features every rollout of ``runs`` recorded."""
    return min((rollout_feature_names(r) for r in runs), key=len, default=CONTEXT_FEATURE_NAMES)

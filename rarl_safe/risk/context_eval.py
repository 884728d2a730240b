"""Training and scoring the context recogniser on labelled SUMO rollouts (``risk-eval``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.collect import Rollout
from rarl_safe.risk.context import ContextParams, confusion, fit_context
from rarl_safe.risk.context_features import CONTEXT_NAMES

FloatArray = NDArray[np.float64]


def context_samples(runs: Sequence[Rollout]) -> tuple[FloatArray, NDArray[np.int64]]:
    """(S, C) context features and (S,) labels of the controlled vehicles' steps."""
    labelled = [r.context >= 0 for r in runs]
    return (np.concatenate([r.context_features[m] for r, m in zip(runs, labelled, strict=True)]),
            np.concatenate([r.context[m] for r, m in zip(runs, labelled,
                                                          strict=True)]).astype(np.int64))


def _scores(params: ContextParams, runs: Sequence[Rollout]) -> dict[str, Any]:
    x, y = context_samples(runs)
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
                    source: str) -> tuple[ContextParams, dict[str, Any]]:
    """Fit on every ``train`` rollout; accuracy and the confusion matrix (rows = true context,
    columns = recognised, order ``classes``) on ``test``, overall and per scenario family."""
    x, y = context_samples(train)
    params = fit_context(x, y, np.random.default_rng(0), source=f"context labels, {source}")
    overall = _scores(params, test)
    by_family = {fam: _scores(params, [r for r in test if r.name.startswith(fam)])
                 for fam in families}
    return params, {**overall, "classes": list(CONTEXT_NAMES), "train_samples": int(y.size),
                    "accuracy_by_family": {f: m["accuracy"] for f, m in by_family.items()},
                    "by_family": by_family}

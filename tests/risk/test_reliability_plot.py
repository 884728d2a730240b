"""``reliability.png`` of ``rarl-safe risk-eval``: drawn from the metrics' reliability data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rarl_safe.risk.offline.evaluate import MODEL_NAMES, plot, scores

pytest.importorskip("matplotlib")


def test_reliability_plot_with_bin_counts(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    y = (rng.random(2000) < 0.05).astype(np.int8)
    metrics = {name: scores(np.clip(0.04 + 0.5 * y * rng.random(2000), 0, 1), y)
               for name in (*MODEL_NAMES, "ensemble")}
    metrics["data"] = {"test_samples": 2000, "test_positive_rate": float(y.mean())}
    assert plot(metrics, tmp_path / "reliability.png")
    assert (tmp_path / "reliability.png").read_bytes()[:4] == b"\x89PNG"
    assert sum(metrics["ensemble"]["reliability"]["count"]) == 2000

"""Reliability diagrams with equal-count bins (docs/risk.md): predicted conflict probability
against the observed rate, each point annotated with its bin's sample count, the axes
zoomed to the data (the predictions here are mostly below a few per cent, where the usual
ten equal-width bins put nearly every sample in the first one)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.offline.metrics import brier

FloatArray = NDArray[np.float64]


def equal_count_bins(p: FloatArray, y: FloatArray,
                     n_bins: int = 10) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """Mean prediction, observed rate and count of ``n_bins`` bins of (about) equal count
    over the sorted predictions (ties may share a bin boundary)."""
    order = np.argsort(p, kind="stable")
    parts = [part for part in np.array_split(order, min(n_bins, max(p.size, 1))) if part.size]
    return (np.array([p[k].mean() for k in parts]), np.array([y[k].mean() for k in parts]),
            np.array([k.size for k in parts], dtype=np.int64))


def reliability_png(path: Path, title: str, y: FloatArray, curves: dict[str, FloatArray],
                    n_bins: int = 10) -> bool:
    """Draw one reliability diagram (one line per entry of ``curves``, the predictions of
    the labels ``y``) to ``path``; False when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, ax = plt.subplots(figsize=(6, 5.5))
    top = 0.0
    for name, p in curves.items():
        mean_p, rate, count = equal_count_bins(np.asarray(p, float), np.asarray(y, float),
                                               n_bins)
        line = ax.plot(mean_p, rate, "o-", label=f"{name} (Brier {brier(p, y):.4f})")[0]
        for x, r, c in zip(mean_p, rate, count, strict=True):
            ax.annotate(str(int(c)), (x, r), textcoords="offset points", xytext=(3, 3),
                        fontsize=7, color=line.get_color())
        top = max(top, float(mean_p.max()), float(rate.max()))
    top = min(1.0, 1.1 * top) if top > 0 else 1.0
    ax.plot([0, top], [0, top], "k:", lw=1, label="perfect calibration")
    ax.set(xlim=(0, top), ylim=(0, top), xlabel="mean predicted conflict probability (bin)",
           ylabel="observed conflict rate (bin)")
    ax.set_title(f"{title}\n{y.size} samples, {int(np.sum(y))} positive; {n_bins} equal-count "
                 f"bins, numbers = samples per bin", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True

"""Reliability diagrams for rare events (docs/risk.md): predicted conflict probability
against the observed rate over fixed bins spaced about logarithmically (the predictions are
mostly below a few per cent, where ten equal-width bins put nearly every sample into the
first one), on symmetric-log axes, with the samples per bin (and, annotated, the positives)
in a panel below."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.offline.metrics import brier

FloatArray = NDArray[np.float64]
BIN_EDGES = (0.0, 1e-3, 2e-3, 5e-3, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


def binned(p: FloatArray, y: FloatArray, edges: tuple[float, ...] = BIN_EDGES,
           ) -> tuple[FloatArray, FloatArray, NDArray[np.int64], NDArray[np.int64]]:
    """Per bin ``[edges[k], edges[k + 1])`` (the last one closed): mean prediction and
    observed rate (nan where empty), samples and positives."""
    which = np.clip(np.searchsorted(np.asarray(edges), p, side="right") - 1, 0, len(edges) - 2)
    count = np.bincount(which, minlength=len(edges) - 1)
    positive = np.bincount(which, weights=y, minlength=len(edges) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_p = np.bincount(which, weights=p, minlength=len(edges) - 1) / count
        rate = positive / count
    return mean_p, rate, count.astype(np.int64), np.rint(positive).astype(np.int64)


def reliability_png(path: Path, title: str, y: FloatArray, curves: dict[str, FloatArray],
                    edges: tuple[float, ...] = BIN_EDGES) -> bool:
    """Draw one reliability diagram (one line per entry of ``curves``, predictions of the
    labels ``y``) to ``path``; False when matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    y = np.asarray(y, dtype=float)
    fig, (ax, bars) = plt.subplots(2, 1, figsize=(7, 7.5), height_ratios=(3, 1.3),
                                   sharex=False)
    n_bins = len(edges) - 1
    width = 0.8 / max(len(curves), 1)
    for j, (name, p) in enumerate(curves.items()):
        p = np.asarray(p, dtype=float)
        mean_p, rate, count, positive = binned(p, y, edges)
        keep = count > 0
        line = ax.plot(mean_p[keep], rate[keep], "o-",
                       label=f"{name} (Brier {brier(p, y):.4f})")[0]
        slots = np.arange(len(count)) + (j - (len(curves) - 1) / 2) * width
        bars.bar(slots, count, width=width, color=line.get_color(), label=name)
        for s, c, k in zip(slots, count, positive, strict=True):
            if c:
                bars.annotate(f"{c}\n({k}+)", (s, c), ha="center", va="bottom", fontsize=5.5)
    ax.plot([0, 1], [0, 1], "k:", lw=1, label="perfect calibration")
    for axis in (ax.set_xscale, ax.set_yscale):
        axis("symlog", linthresh=1e-3)
    ax.set(xlim=(0, 1), ylim=(0, 1), xlabel="mean predicted conflict probability in the bin",
           ylabel="observed conflict rate in the bin")
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}\n{y.size} samples, {int(y.sum())} positive; bin edges "
                 f"{', '.join(f'{e:g}' for e in edges)}", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    bars.set_yscale("log")
    bars.set_xticks(np.arange(n_bins),
                    [f"{a:g}-{b:g}" for a, b in itertools.pairwise(edges)],
                    fontsize=7, rotation=30)
    bars.set(ylabel="samples per bin", xlabel="predicted probability bin (annotated: "
                                              "samples, positives)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True

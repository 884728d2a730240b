"""A monotone recalibration of the ensemble's output, fitted on real recordings
(docs/risk.md, "Real-data calibration"): the SUMO-calibrated posterior's levels do not carry
over to real traffic, its order mostly does.

The map is the isotonic (pool-adjacent-violators) regression of labels on the ensemble mean,
made strictly increasing by interpolating linearly between the centres of its blocks, through
(0, 0) below the first one and to (1, 1) above the last: an increasing map keeps the ranking
(the AUROC) exactly. It maps the ensemble's mean; the upper quantile and the variance keep
the posterior's spread on the logit scale (see :meth:`MonotoneMap.apply`). Fitted by
:mod:`rarl_safe.risk.offline.real_calibration`; shipped as ``data/real_calibration.json``.
The members keep their SUMO calibration (the map is fitted on the ensemble only).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe._io import write_json_atomic
from rarl_safe.risk.estimate import RiskEstimate, risk_estimate

FloatArray = NDArray[np.float64]
PROB_FLOOR = 1e-6  # as the member maps' (calibration.PROB_FLOOR): logits stay finite
REAL_CALIBRATION_FILE = "real_calibration.json"
CALIBRATIONS = ("sim", "real")


@dataclass(frozen=True)
class MonotoneMap:
    """A strictly increasing piecewise-linear map of [0, 1] onto itself."""

    knots_x: FloatArray
    """(K,) strictly increasing inputs in [0, 1], 0 first and 1 last."""
    knots_y: FloatArray
    """(K,) strictly increasing outputs in [0, 1], 0 first and 1 last."""
    source: str = ""
    """What it was fitted on."""
    n_samples: int = 0
    """Number of labelled samples it was fitted on."""

    def __post_init__(self) -> None:
        x, y = np.asarray(self.knots_x, dtype=float), np.asarray(self.knots_y, dtype=float)
        if x.ndim != 1 or x.shape != y.shape or x.size < 2:
            raise ValueError(f"knots_x and knots_y must be 1-d of one length >= 2, got "
                             f"{x.shape} and {y.shape}")
        for name, v in (("knots_x", x), ("knots_y", y)):
            if not np.all(np.isfinite(v)):
                raise ValueError(f"{name}[{int(np.flatnonzero(~np.isfinite(v))[0])}] is not "
                                 f"finite")
            if v[0] != 0.0 or v[-1] != 1.0:
                raise ValueError(f"{name} must run from 0 to 1, got {v[0]} .. {v[-1]}")
            bad = np.flatnonzero(np.diff(v) <= 0.0)
            if bad.size:
                k = int(bad[0])
                raise ValueError(f"{name} must increase strictly: {name}[{k}] = {v[k]}, "
                                 f"{name}[{k + 1}] = {v[k + 1]}")
        object.__setattr__(self, "knots_x", x)
        object.__setattr__(self, "knots_y", y)

    def __call__(self, p: FloatArray) -> FloatArray:
        """The map at ``p`` (clipped to [0, 1] first)."""
        return np.asarray(np.interp(np.clip(p, 0.0, 1.0), self.knots_x, self.knots_y))

    def slope(self, p: FloatArray) -> FloatArray:
        """The map's slope at ``p`` (the right-hand one at a knot)."""
        k = np.clip(np.searchsorted(self.knots_x, np.clip(p, 0.0, 1.0), side="right") - 1,
                    0, self.knots_x.size - 2)
        return np.asarray(np.diff(self.knots_y)[k] / np.diff(self.knots_x)[k])

    def apply(self, est: RiskEstimate) -> RiskEstimate:
        """The ensemble's mean through the map (what the map was fitted on); its spread kept
        on the logit scale: the upper quantile and the variance move with the mean's shift
        ``c = logit(map(m)) - logit(m)`` (``q -> sigmoid(logit q + c)``, the variance by the
        delta method of that shift at the mean, capped at ``m (1 - m)``), as a change of base
        rate would move them. (The map itself is fitted on means only: sending the quantile
        through it would read it far beyond the means it was fitted on.) The members
        unchanged."""
        raw = np.clip(est.mean, PROB_FLOOR, 1.0 - PROB_FLOOR)
        mean = np.clip(self(est.mean), PROB_FLOOR, 1.0 - PROB_FLOOR)
        shift = _logit(mean) - _logit(raw)
        upper = np.asarray(1.0 / (1.0 + np.exp(-(_logit(
            np.clip(est.upper_quantile, PROB_FLOOR, 1.0 - PROB_FLOOR)) + shift))))
        slope = mean * (1.0 - mean) / (raw * (1.0 - raw))
        variance = np.minimum(est.variance * slope**2, mean * (1.0 - mean))
        return risk_estimate(est.ids, mean, variance, np.maximum(upper, mean),
                             est.members, est.shield_statistic)

    def to_json_dict(self) -> dict[str, Any]:
        return {"knots_x": self.knots_x.tolist(), "knots_y": self.knots_y.tolist(),
                "source": self.source, "n_samples": self.n_samples}

    @classmethod
    def from_json_dict(cls, data: dict[str, Any]) -> MonotoneMap:
        unknown = set(data) - {"knots_x", "knots_y", "source", "n_samples"}
        if unknown:
            raise ValueError(f"unknown keys in a monotone map: {sorted(unknown)}")
        return cls(np.asarray(data["knots_x"], dtype=float),
                   np.asarray(data["knots_y"], dtype=float), str(data.get("source", "")),
                   int(data.get("n_samples", 0)))

    def save(self, path: Path) -> None:
        """Write JSON atomically (``rarl_safe._io.write_json_atomic``)."""
        write_json_atomic(path, self.to_json_dict(), indent=1)

    @classmethod
    def load(cls, path: Path) -> MonotoneMap:
        return cls.from_json_dict(json.loads(Path(path).read_text()))


def _logit(p: FloatArray) -> FloatArray:
    return np.asarray(np.log(p) - np.log1p(-p))


def isotonic_map(p: FloatArray, y: FloatArray, source: str = "") -> MonotoneMap:
    """Pool adjacent violators of labels ``y`` on predictions ``p`` (ties pooled first), the
    blocks' (mean p, mean y) as knots, made strictly increasing (a block whose rate is 0 or 1
    or not above the previous one is merged), with (0, 0) and (1, 1) added."""
    p, y = np.asarray(p, dtype=float), np.asarray(y, dtype=float)
    if p.shape != y.shape or p.ndim != 1 or p.size == 0:
        raise ValueError(f"p and y must be 1-d of one nonzero length, got {p.shape}, {y.shape}")
    order = np.argsort(p, kind="stable")
    xs, start = np.unique(p[order], return_index=True)
    counts = np.diff(np.append(start, p.size)).astype(float)
    sums = np.add.reduceat(y[order], start)
    blocks: list[list[float]] = []  # [sum x, sum y, count]
    for x, s, c in zip(xs * counts, sums, counts, strict=True):
        blocks.append([x, s, c])
        # pool while not strictly increasing, or where the knot would hit 0 or 1 (the ends)
        while len(blocks) > 1 and blocks[-1][1] / blocks[-1][2] <= blocks[-2][1] / blocks[-2][2]:
            last = blocks.pop()
            for k in range(3):
                blocks[-1][k] += last[k]
    kx = np.array([b[0] / b[2] for b in blocks])
    ky = np.array([b[1] / b[2] for b in blocks])
    keep = (kx > 0.0) & (kx < 1.0) & (ky > 0.0) & (ky < 1.0)
    kx, ky = kx[keep], ky[keep]
    return MonotoneMap(np.concatenate([[0.0], kx, [1.0]]), np.concatenate([[0.0], ky, [1.0]]),
                       source=source, n_samples=int(p.size))


def load_real_calibration(path: Path | None = None) -> MonotoneMap:
    """The shipped real-data recalibration (``data/real_calibration.json``)."""
    return MonotoneMap.load(path or Path(__file__).parent / "data" / REAL_CALIBRATION_FILE)

"""The risk models on recorded (NGSIM-derived) scenes: metrics where the recorded future gives
labels, and the distribution of the posterior risk by scenario type (``risk-eval
--replay-data DIR``, which scores the parameters it has just fitted; ``python -m
rarl_safe.risk.offline.evaluate_replay`` scores the shipped ones).

Labels follow :mod:`rarl_safe.risk.offline.labels` on the recorded trajectories, with one change: a
step is only scored when the vehicle is still recorded at the end of its horizon (a recording
window ends where the road goes on, so leaving it is censoring, not safety).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.estimate import MODEL_NAMES
from rarl_safe.risk.estimator import RiskEstimator
from rarl_safe.risk.features import FEATURE_NAMES, FeatureExtractor
from rarl_safe.risk.offline.labels import (
    conflict_events,
    future_conflict_labels,
    time_to_collision_s,
)
from rarl_safe.risk.offline.metrics import auroc, brier, ece
from rarl_safe.risk.offline.provenance import run_stamp
from rarl_safe.risk.params import RiskParams, load_default_params
from rarl_safe.risk.scene import check_scene
from scenarios.replay import LaneMap, Trajectories, load_commonroad, load_ngsim_csv, replay_scenes

FloatArray = NDArray[np.float64]
QUANTILES = (0.5, 0.9, 0.99)
HIST_EDGES = (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)


def score_recording(t: Trajectories, params: RiskParams, cfg: RiskConfig,
                    seed: int = 0, lane_map: LaneMap | None = None) -> dict[str, Any]:
    """Run the estimator over a recording; per valid sample: each model's posterior mean, the
    TTC baseline, the label, the raw features and the vehicle's column; the follower speed and
    TTC at every conflict event (``event_*``, present steps). Vehicles of different segments
    never share a scene and have distinct ids (so distinct columns below)."""
    est = RiskEstimator(params, np.random.default_rng(seed),
                        replace(cfg, ensemble=replace(cfg.ensemble,
                                                      update_unweighted_members=True)))
    first = int(t.step.min())
    steps = int(t.step.max()) - first + 1
    ids = sorted(set(t.vehicle_id))
    col = {v: i for i, v in enumerate(ids)}
    shape = (steps, len(ids))
    present = np.zeros(shape, dtype=bool)
    ttc = np.full(shape, np.inf)
    speed = np.zeros(shape)
    extractor = FeatureExtractor(cfg.features, cfg.aggressiveness)  # the estimator's own, apart
    features = np.zeros((*shape, len(FEATURE_NAMES)))
    preds = {name: np.zeros(shape) for name in (*MODEL_NAMES, "ensemble")}
    inv_ttc = np.zeros(shape)
    for scene in replay_scenes(t, lane_map):
        k = scene.step - first
        cols = np.array([col[v] for v in scene.ids], dtype=np.int64)
        checked = check_scene(scene)
        out = est.update(scene)
        present[k, cols] = True
        ttc[k, cols] = time_to_collision_s(checked)
        speed[k, cols] = checked.speed_mps
        features[k, cols] = extractor.extract(checked)
        inv_ttc[k, cols] = 1.0 / np.maximum(ttc[k, cols], 1e-6)  # 1 / inf = 0, no warning
        preds["ensemble"][k, cols] = out.mean
        for name in MODEL_NAMES:
            preds[name][k, cols] = out.members[name].mean
    events = conflict_events(ttc, np.zeros(shape, dtype=bool), cfg.labels)
    labels, valid = future_conflict_labels(events, present, t.dt_s, cfg.labels)
    h = max(round(cfg.labels.horizon_s / t.dt_s), 1)
    still_there = np.zeros(shape, dtype=bool)
    still_there[: steps - h] = present[h:]
    valid &= still_there
    vehicle = np.broadcast_to(np.arange(len(ids)), shape)
    return {"labels": labels[valid], "present": {n: p[present] for n, p in preds.items()},
            **{n: p[valid] for n, p in preds.items()},
            "vehicle": vehicle[valid], "features": features[valid],
            "event_speed_mps": speed[events & present],
            "event_ttc_s": ttc[events & present],
            "ttc_baseline": (inv_ttc[valid] > 1.0 / cfg.labels.ttc_threshold_s).astype(float)}


def _metrics(scored: dict[str, Any]) -> dict[str, Any]:
    y = scored["labels"]
    out: dict[str, Any] = {"samples": int(y.size), "positive": int(y.sum())}
    if y.size == 0 or y.min() == y.max():
        out["note"] = "labels of one class only: AUROC undefined, no metrics"
        return out
    for name in (*MODEL_NAMES, "ensemble", "ttc_baseline"):
        p = scored[name]
        out[name] = {"auroc": auroc(p, y), "brier": brier(p, y), "ece": ece(p, y)}
    return out


def distribution(p: FloatArray) -> dict[str, Any]:
    """Quantiles, mean and histogram of posterior risk values."""
    if p.size == 0:
        return {"samples": 0}
    hist, _ = np.histogram(p, bins=np.asarray(HIST_EDGES))
    return {"samples": int(p.size), "mean": float(p.mean()),
            **{f"q{round(q * 100)}": float(np.quantile(p, q)) for q in QUANTILES},
            "max": float(p.max()), "histogram_edges": list(HIST_EDGES),
            "histogram": hist.tolist()}


def load_recordings(data_dir: Path) -> list[tuple[Trajectories, LaneMap | None]]:
    """``data_dir/commonroad-ngsim/*.xml`` (with their lane maps) and
    ``data_dir/ngsim-peachtree-sample/*.csv``, in that order, sorted by name."""
    recordings: list[tuple[Trajectories, LaneMap | None]] = [
        load_commonroad(p) for p in sorted((data_dir / "commonroad-ngsim").glob("*.xml"))]
    recordings += [(load_ngsim_csv(p), None) for p in
                   sorted((data_dir / "ngsim-peachtree-sample").glob("*.csv"))]
    return recordings


def replay_metrics(data_dir: Path, params: RiskParams, cfg: RiskConfig,
                   out_dir: Path | None = None) -> dict[str, Any]:
    """Metrics per recording and pooled, and the ensemble's posterior distribution by
    scenario type, over ``data_dir/commonroad-ngsim/*.xml`` and
    ``data_dir/ngsim-peachtree-sample/*.csv``."""
    recordings = load_recordings(data_dir)
    if not recordings:
        return {"note": f"no recordings found under {data_dir}"}
    per_file: dict[str, Any] = {}
    pooled: dict[str, list[FloatArray]] = {}
    by_type: dict[str, list[FloatArray]] = {}
    for t, lane_map in recordings:
        scored = score_recording(t, params, cfg, lane_map=lane_map)
        name = Path(t.source).name
        per_file[name] = {"scenario_type": t.scenario_type, "tags": list(t.tags),
                          **_metrics(scored),
                          "posterior_ensemble_mean": distribution(scored["present"]["ensemble"])}
        for key in ("labels", *MODEL_NAMES, "ensemble", "ttc_baseline"):
            pooled.setdefault(key, []).append(scored[key])
        by_type.setdefault(t.scenario_type, []).append(scored["present"]["ensemble"])
    merged = {k: np.concatenate(v) for k, v in pooled.items()}
    return {"recordings": per_file, "pooled": _metrics(merged),
            "posterior_by_scenario_type": {k: distribution(np.concatenate(v))
                                           for k, v in by_type.items()},
            "label_note": "labels from the recorded future; steps whose horizon leaves the "
                          "recording are censored"}


def write_json(data: dict[str, Any], path: Path) -> None:
    """Atomically (a temporary file in the same folder, then ``os.replace``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as fh:
        json.dump(data, fh, indent=2)
    os.replace(fh.name, path)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m rarl_safe.risk.offline.evaluate_replay``: the recorded-scene table with the
    *shipped* parameters (``risk-eval --replay-data`` scores the parameters it has just
    fitted instead)."""
    parser = argparse.ArgumentParser(prog="python -m rarl_safe.risk.offline.evaluate_replay",
                                     description=main.__doc__)
    parser.add_argument("--data", type=Path, default=Path("../shared/data"),
                        help="folder with commonroad-ngsim/ and ngsim-peachtree-sample/")
    parser.add_argument("--out", type=Path, default=Path("runs/risk_eval/replay_metrics.json"))
    args = parser.parse_args(argv)
    stamp = run_stamp()  # the code that runs: taken before it does
    metrics = replay_metrics(args.data, load_default_params(), RiskConfig())
    metrics["run"] = stamp
    write_json(metrics, args.out)
    for name, m in metrics.get("recordings", {}).items():
        scores = " ".join(f"{k} auroc {m[k]['auroc']:.3f} brier {m[k]['brier']:.4f}"
                          for k in ("ensemble", "ttc_baseline") if k in m)
        print(f"{name}: {m['samples']} scored, {m['positive']} positive; {scores}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

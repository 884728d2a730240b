"""Fit and evaluate the real-data recalibration of the ensemble (docs/risk.md, "Real-data
calibration"): an isotonic map (:func:`rarl_safe.risk.recalibration.isotonic_map`) of labels
on the SUMO-calibrated ensemble mean, fitted on recorded scenes.

Evaluated leave one recording out: for each recording, the map fitted on all the *other*
recordings is applied to it; per recording (the figures that count: pooling recordings with
positive rates from 0.5 % to 20 % rewards telling recordings apart) and pooled beside
(the held-out predictions concatenated): AUROC, Brier score and ECE of the raw and the
recalibrated ensemble and of the TTC baseline (and, for comparison, of a Platt map
``sigmoid(a logit p + b)`` fitted the same way, not shipped). ``--ship`` writes the map
fitted on every recording as ``rarl_safe/risk/data/real_calibration.json``; ``--plots DIR``
draws the reliability diagram of each held-out recording.

Usage: ``python -m rarl_safe.risk.offline.real_calibration --data ../shared/data
--out DIR/real_calibration_metrics.json [--plots DIR] [--ship]``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.calibration import apply_map
from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.features import FEATURE_NAMES
from rarl_safe.risk.offline.evaluate_replay import load_recordings, score_recording, write_json
from rarl_safe.risk.offline.metrics import auroc, brier, ece
from rarl_safe.risk.offline.provenance import run_stamp
from rarl_safe.risk.offline.sequence_calibration import fit_map as fit_platt
from rarl_safe.risk.params import RiskParams, load_default_params
from rarl_safe.risk.recalibration import REAL_CALIBRATION_FILE, MonotoneMap, isotonic_map

FloatArray = NDArray[np.float64]
SHIPPED = Path(__file__).resolve().parents[1] / "data" / REAL_CALIBRATION_FILE


def _scores(p: FloatArray, y: FloatArray) -> dict[str, float | None]:
    if y.size == 0 or y.min() == y.max():
        return {"auroc": None, "brier": brier(p, y) if y.size else None,
                "ece": ece(p, y) if y.size else None}
    return {"auroc": auroc(p, y), "brier": brier(p, y), "ece": ece(p, y)}


def scored_recordings(data_dir: Path, params: RiskParams,
                      cfg: RiskConfig) -> dict[str, dict[str, Any]]:
    """Per recording (file name): scenario type, labels, the ensemble mean and the TTC
    baseline at its scored steps."""
    out: dict[str, dict[str, Any]] = {}
    for t, lane_map in load_recordings(data_dir):
        s = score_recording(t, params, cfg, lane_map=lane_map)
        out[Path(t.source).name] = {"scenario_type": t.scenario_type,
                                    "labels": s["labels"].astype(float),
                                    "ensemble": s["ensemble"], "ttc_baseline": s["ttc_baseline"],
                                    "diagnosis": label_diagnosis(s)}
    return out


def label_diagnosis(s: dict[str, Any]) -> dict[str, Any]:
    """What the positives of one recording are: how many distinct vehicles carry them (the
    independent conflict episodes are fewer than the positive steps), and the follower's
    speed and TTC at the conflict events (a TTC below 1.5 s at walking pace is a label
    artefact of the threshold, not a hazard)."""
    y, vehicle = s["labels"], s["vehicle"]
    speed, ttc = s["event_speed_mps"], s["event_ttc_s"]
    return {"scored_vehicles": int(np.unique(vehicle).size),
            "vehicles_with_positive_steps": int(np.unique(vehicle[y == 1]).size),
            "event_steps": int(speed.size),
            "event_speed_mps": ({"min": float(speed.min()), "median": float(np.median(speed)),
                                 "max": float(speed.max())} if speed.size else None),
            "event_ttc_s_median": float(np.median(ttc)) if ttc.size else None,
            # each feature alone as a score (below 0.5: lower values are the riskier ones)
            "feature_auroc": ({name: auroc(s["features"][:, j], y)
                               for j, name in enumerate(FEATURE_NAMES)}
                              if y.size and 0 < y.sum() < y.size else None)}


def fit_map(scored: dict[str, dict[str, Any]], names: Sequence[str]) -> MonotoneMap:
    """The isotonic map on the pooled samples of the recordings ``names``."""
    p = np.concatenate([scored[n]["ensemble"] for n in names])
    y = np.concatenate([scored[n]["labels"] for n in names])
    return isotonic_map(p, y, source=f"isotonic on the SUMO-calibrated ensemble mean, "
                                     f"recordings {sorted(names)}")


def leave_one_out(scored: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Per held-out recording: samples, positives, and the scores of the raw ensemble, the
    recalibrated one (map fitted on the others) and the TTC baseline; pooled beside."""
    per: dict[str, Any] = {}
    held: dict[str, list[FloatArray]] = {"labels": [], "raw": [], "recalibrated": [], "ttc": []}
    predictions: dict[str, FloatArray] = {}
    for name, rec in scored.items():
        others = [n for n in scored if n != name]
        mapping = fit_map(scored, others)
        y, raw = rec["labels"], rec["ensemble"]
        recal = mapping(raw)
        # the two-parameter alternative, for comparison: Platt on the logit (not shipped)
        fit_p = np.concatenate([scored[n]["ensemble"] for n in others])
        fit_y = np.concatenate([scored[n]["labels"] for n in others])
        platt = apply_map(raw, *fit_platt(fit_p, fit_y))
        predictions[name] = recal
        per[name] = {"scenario_type": rec["scenario_type"], "samples": int(y.size),
                     "positive": int(y.sum()),
                     "positive_rate": float(y.mean()) if y.size else None,
                     "fitted_on": others,
                     "fit_positive_rate": float(np.concatenate(
                         [scored[n]["labels"] for n in others]).mean()),
                     "ensemble_sim_calibration": _scores(raw, y),
                     "ensemble_real_calibration": _scores(recal, y),
                     "ensemble_platt_calibration_not_shipped": _scores(platt, y),
                     "ttc_baseline": _scores(rec["ttc_baseline"], y),
                     "mean_prediction": {"sim": float(raw.mean()), "real": float(recal.mean())},
                     "labels": rec.get("diagnosis")}
        for key, v in (("labels", y), ("raw", raw), ("recalibrated", recal),
                       ("ttc", rec["ttc_baseline"])):
            held[key].append(v)
    pooled = {k: np.concatenate(v) for k, v in held.items()}
    return {"recordings": per, "pooled_held_out": {
        "samples": int(pooled["labels"].size), "positive": int(pooled["labels"].sum()),
        "ensemble_sim_calibration": _scores(pooled["raw"], pooled["labels"]),
        "ensemble_real_calibration": _scores(pooled["recalibrated"], pooled["labels"]),
        "ttc_baseline": _scores(pooled["ttc"], pooled["labels"])},
        "_predictions": predictions}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rarl_safe.risk.offline.real_calibration",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("../shared/data"),
                        help="folder with commonroad-ngsim/ and ngsim-peachtree-sample/")
    parser.add_argument("--out", type=Path,
                        default=Path("risk_eval") / "real_calibration_metrics.json")
    parser.add_argument("--plots", type=Path, default=None,
                        help="folder for one reliability diagram per held-out recording")
    parser.add_argument("--ship", action="store_true",
                        help="write the map fitted on every recording as the shipped "
                             "rarl_safe/risk/data/real_calibration.json")
    args = parser.parse_args(argv)
    stamp = run_stamp()  # the code that runs: taken before it does
    scored = scored_recordings(args.data, load_default_params(), RiskConfig())
    if not scored:
        raise ValueError(f"no recordings found under {args.data}")
    report = leave_one_out(scored)
    predictions = report.pop("_predictions")
    full = fit_map(scored, list(scored))
    report["run"] = {**stamp, "params": "shipped risk_params.json"}
    report["shipped_map"] = full.to_json_dict()
    write_json(report, args.out)
    if args.ship:
        full.save(SHIPPED)
    if args.plots is not None:
        from rarl_safe.risk.offline.reliability_plots import reliability_png

        for name, rec in scored.items():
            reliability_png(args.plots / f"reliability_{Path(name).stem}.png",
                            f"{name} (held out)", rec["labels"],
                            {"sim calibration": rec["ensemble"],
                             "real calibration (LORO)": predictions[name]})
    for name, m in report["recordings"].items():
        cells = " | ".join(
            f"{k} " + ("-" if m[k]["auroc"] is None else f"{m[k]['auroc']:.3f}")
            + (f"/{m[k]['brier']:.4f}" if m[k]["brier"] is not None else "")
            for k in ("ensemble_sim_calibration", "ensemble_real_calibration", "ttc_baseline"))
        print(f"{name}: {m['samples']} scored, {m['positive']} positive; {cells}")
    print(json.dumps(report["pooled_held_out"]))
    print(f"wrote {args.out}" + (f" and {SHIPPED}" if args.ship else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

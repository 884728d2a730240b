"""Numbers of a replay: risk, interventions by risk level, barrier violations, contexts."""

from __future__ import annotations

from typing import Any

import numpy as np

from rarl_safe.replay.analysis import Samples
from rarl_safe.replay.config import ReplayConfig
from rarl_safe.risk.context_features import CONTEXT_NAMES
from rarl_safe.shield import Reason
from scenarios.replay import Trajectories

#: Violations listed individually in replay.json (the count covers all of them).
MAX_LISTED = 50


def _float(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def context_scores(s: Samples) -> dict[str, Any]:
    """Recognised vs motion-derived context: accuracy, recall per derived class, confusion."""
    true = np.asarray(s.derived_context, dtype=np.int64)
    pred = np.asarray(s.context, dtype=np.int64)
    k = len(CONTEXT_NAMES)
    if true.size == 0:
        return {"samples": 0}
    conf = np.bincount(true * k + pred, minlength=k * k).reshape(k, k)
    support = conf.sum(axis=1)
    present = support > 0
    majority = float(support.max() / true.size)
    return {
        "samples": int(true.size), "accuracy": float((true == pred).mean()),
        "majority_class_share": majority,
        "recall": {CONTEXT_NAMES[c]: float(conf[c, c] / support[c])
                   for c in np.flatnonzero(present)},
        "support": {CONTEXT_NAMES[c]: int(support[c]) for c in np.flatnonzero(present)},
        "recognised": {CONTEXT_NAMES[c]: int(n) for c, n in enumerate(conf.sum(axis=0)) if n},
        "classes": list(CONTEXT_NAMES), "confusion": conf.tolist(),
        "note": "rows: derived from the recorded motion (docs/replay.md), columns: recognised"}


def summarise(t: Trajectories, s: Samples, cfg: ReplayConfig, fmt: str,
              extra: dict[str, Any]) -> dict[str, Any]:
    """The content of replay.json."""
    n = len(s.vehicle)
    risk = np.asarray(s.risk)
    inter = np.asarray(s.intervened, dtype=bool)
    lowered = np.asarray(s.lowered_mps2)
    barrier = np.asarray(s.barrier_m)
    reason = np.asarray(s.reason)
    edges = np.asarray(cfg.risk_bins)
    which = np.clip(np.searchsorted(edges, risk, side="right") - 1, 0, edges.size - 2)
    by_level = []
    for b in range(edges.size - 1):
        sel = which == b
        by_level.append({"risk_from": float(edges[b]), "risk_to": float(edges[b + 1]),
                         "samples": int(sel.sum()), "interventions": int(inter[sel].sum()),
                         "rate": float(inter[sel].mean()) if sel.any() else None})
    violated = np.flatnonzero(np.nan_to_num(barrier, nan=np.inf) < 0.0)
    listed = violated[np.argsort(barrier[violated])][:MAX_LISTED]
    size = lowered[inter]
    top = int(np.argmax(risk)) if n else -1
    lane_changes = int(np.count_nonzero(s.lane_change))
    return {
        "file": t.source, "format": fmt, "scenario_type": t.scenario_type,
        "tags": list(t.tags), "dt_s": t.dt_s, "rows": t.n_rows,
        "vehicles": t.n_vehicles, "segments": int(t.segments.max()) + 1,
        "steps": len({(a, b) for a, b in zip(s.segment, s.step, strict=True)}),
        "vehicle_steps": n,
        "dropped_rows": extra.get("dropped_rows", {}),
        "recorded_leaders_unused": {
            "not in the scene": extra.get("recorded_leader_absent", 0),
            "not ahead": extra.get("recorded_leader_behind", 0)},
        "risk_statistic": cfg.risk_statistic,
        "risk_calibration": cfg.calibration,
        "risk_mean": float(risk.mean()) if n else None,
        "risk_quantiles": ({f"q{q}": float(np.quantile(risk, q / 100)) for q in (50, 90, 99)}
                           | {"max": float(risk.max())}) if n else {},
        "posterior_mean_mean": float(np.mean(s.risk_mean)) if n else None,
        "interventions": int(inter.sum()),
        "intervention_rate": float(inter.mean()) if n else None,
        "intervention_size_mps2": ({"mean": float(size.mean()), "median": float(
            np.median(size)), "max": float(size.max())} if size.size else {}),
        "interventions_by_risk_level": by_level,
        "reasons": {Reason(int(r)).name.lower(): int((reason == r).sum())
                    for r in np.unique(reason)},
        "recorded_lane_changes": lane_changes,
        "lane_changes_refused": int(np.count_nonzero(s.lane_change_refused)),
        "vehicle_steps_with_relations": int(np.isfinite(barrier).sum()),
        "barrier_violations": int(violated.size),
        "barrier_violation_rate": float(violated.size / max(int(np.isfinite(barrier).sum()), 1)),
        "barrier_violation_vehicles": len({s.vehicle[i] for i in violated.tolist()}),
        "worst_barrier_violations": [
            {"vehicle": s.vehicle[i], "segment": s.segment[i], "time_s": s.step[i] * t.dt_s,
             "x_m": s.x_m[i], "y_m": s.y_m[i], "speed_mps": s.speed_mps[i],
             "gap_m": _float(s.gap_m[i]), "required_gap_m": _float(s.required_m[i]),
             "barrier_m": float(barrier[i]), "risk": s.risk[i]} for i in listed.tolist()],
        "highest_risk": ({"vehicle": s.vehicle[top], "segment": s.segment[top],
                          "time_s": s.step[top] * t.dt_s, "risk": float(risk[top]),
                          "barrier_m": _float(barrier[top])} if n else {}),
        "context": context_scores(s),
        "config": {"seed": cfg.seed, "intervention_tol_mps2": cfg.intervention_tol_mps2,
                   "shield_accel_min_mps2": cfg.shield.accel_min_mps2,
                   "shield_accel_max_mps2": cfg.shield.accel_max_mps2,
                   "leader_brake_mps2": cfg.shield.leader_brake},
    }

"""Can the particle filter earn ensemble weight? A search over its random walk and evidence
weight (docs/risk.md, "What each member contributes").

With the shipped parameters, the Kalman and logistic members' calibrated means are recorded
online on the validation rollouts (seed 2). For every walk (``walk_std``, ``mean_reversion``)
and evidence weight ``alpha`` of the grid, the particle filter is run on the same rollouts,
its Platt map fitted (as ``sequence_calibration`` does) and the stacking weights of the three
members refitted by the same least-Brier simplex grid; reported per setting: the particle
member's validation Brier score alone, its stacking weight and the stack's validation Brier
score. The setting whose stack scores best is then scored on the held-out rollouts (seed 3):
the particle member alone and the stack, against the shipped ensemble.

Usage: ``python -m rarl_safe.risk.offline.particle_search --cache DIR [--out FILE]``.
"""

from __future__ import annotations

import argparse
import itertools
import json
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.calibration import apply_map
from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.offline.collect import Rollout
from rarl_safe.risk.offline.evaluate import predictions, rollouts, write_json
from rarl_safe.risk.offline.metrics import auroc, brier, ece
from rarl_safe.risk.offline.provenance import run_stamp
from rarl_safe.risk.offline.sequence_calibration import fit_map, stack_weights
from rarl_safe.risk.params import RiskParams, load_default_params
from rarl_safe.risk.particle import ParticleFilter

FloatArray = NDArray[np.float64]
WALK_STD = (0.1, 0.25, 0.5)
MEAN_REVERSION = (0.005, 0.02, 0.1)
ALPHAS = (0.1, 0.5, 1.0)


def particle_means(runs: Sequence[Rollout], params: RiskParams, cfg: RiskConfig,
                   alpha: float) -> FloatArray:
    """Uncalibrated particle-member means at the valid samples of ``runs`` (run online, each
    rollout from a fresh state, seeded by its index)."""
    out = []
    for k, run in enumerate(runs):
        pf = ParticleFilter(cfg.particle, params.base_rate, cfg.ensemble.quantile,
                            np.random.default_rng(k), alpha)
        arr = np.zeros(run.present.shape)
        for t in range(run.present.shape[0]):
            ids, cols = run.step_ids(t)
            z = params.standardise(run.features[t, cols])
            arr[t, cols] = pf.update(ids, params.log_likelihood_ratio(z)).mean
        out.append(arr[run.valid])
    return np.concatenate(out)


def _scores(p: FloatArray, y: FloatArray) -> dict[str, float]:
    return {"auroc": auroc(p, y), "brier": brier(p, y), "ece": ece(p, y)}


def search(params: RiskParams, cfg: RiskConfig, validation: Sequence[Rollout],
           test: Sequence[Rollout]) -> dict[str, Any]:
    """The report of the module docstring."""
    yv = np.concatenate([r.labels[r.valid] for r in validation]).astype(float)
    yt = np.concatenate([r.labels[r.valid] for r in test]).astype(float)
    val = [predictions(r, params, cfg, seed=k) for k, r in enumerate(validation)]
    tst = [predictions(r, params, cfg, seed=k) for k, r in enumerate(test)]
    kalman_v, logistic_v = (np.concatenate([p[m] for p in val]) for m in ("kalman", "logistic"))
    rows: list[dict[str, Any]] = []
    best: tuple[float, dict[str, Any], RiskConfig] | None = None
    for walk, reversion, alpha in itertools.product(WALK_STD, MEAN_REVERSION, ALPHAS):
        c = replace(cfg, particle=replace(cfg.particle, walk_std=walk,
                                          mean_reversion=reversion))
        raw = particle_means(validation, params, c, alpha)
        a, b = fit_map(raw, yv)
        pf = apply_map(raw, a, b)
        weights = stack_weights(np.stack([pf, kalman_v, logistic_v], axis=1), yv)
        stacked = np.stack([pf, kalman_v, logistic_v], axis=1) @ weights
        row = {"walk_std": walk, "mean_reversion": reversion, "alpha": alpha,
               "map": [a, b], "particle_validation_brier": brier(pf, yv),
               "weights": weights.tolist(), "stack_validation_brier": brier(stacked, yv)}
        rows.append(row)
        print(json.dumps(row), flush=True)
        if best is None or row["stack_validation_brier"] < best[0]:
            best = (row["stack_validation_brier"], row, c)
    assert best is not None
    _, row, c = best
    raw_t = particle_means(test, params, c, row["alpha"])
    pf_t = apply_map(raw_t, *row["map"])
    kalman_t, logistic_t = (np.concatenate([p[m] for p in tst]) for m in ("kalman", "logistic"))
    stacked_t = np.stack([pf_t, kalman_t, logistic_t], axis=1) @ np.asarray(row["weights"])
    return {"validation_samples": int(yv.size), "test_samples": int(yt.size),
            "shipped_stack_validation_brier": brier(
                np.stack([np.concatenate([p[m] for p in val]) for m in
                          ("particle", "kalman", "logistic")], axis=1)
                @ params.ensemble_weights, yv),
            "grid": rows, "best": row,
            "best_on_test": {"particle_alone": _scores(pf_t, yt), "stack": _scores(stacked_t, yt),
                             "shipped_ensemble": _scores(np.concatenate(
                                 [p["ensemble"] for p in tst]), yt)}}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rarl_safe.risk.offline.particle_search",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=Path("risk_eval") / "particle_search.json")
    parser.add_argument("--duration-s", type=float, default=180.0)
    args = parser.parse_args(argv)
    stamp = run_stamp()  # the code that runs: taken before it does
    cfg = RiskConfig()
    report = search(load_default_params(), cfg, rollouts([2], args.duration_s, cfg, args.cache),
                    rollouts([3], args.duration_s, cfg, args.cache))
    report["run"] = stamp
    write_json(report, args.out)
    print(json.dumps({k: report[k] for k in ("best", "best_on_test")}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

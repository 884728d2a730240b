"""What each member of the ensemble contributes, on held-out SUMO rollouts (docs/risk.md).

With the shipped parameters, every member's calibrated posterior mean is recorded online
(``evaluate.predictions``) on the validation rollouts (``--validation-seed``, the split that
fitted the shipped stacking weights) and on the held-out test rollouts (``--test-seed``).
Reported on the test rollouts: AUROC, Brier score and ECE of each member alone, of the stack of
all three and of each stack without one member; each stack's weights are refitted on the
validation rollouts by the same least-Brier grid on the simplex as the shipped ones (step
0.02). Usage: ``python -m rarl_safe.risk.offline.ablation --cache DIR [--out FILE]`` (the
rollouts of ``rarl-safe risk-eval --cache DIR`` are reused; missing ones are collected).
"""

from __future__ import annotations

import argparse
import itertools
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.estimate import MODEL_NAMES
from rarl_safe.risk.offline.evaluate import predictions, rollouts, write_json
from rarl_safe.risk.offline.metrics import auroc, brier, ece
from rarl_safe.risk.offline.provenance import run_stamp
from rarl_safe.risk.params import RiskParams, load_default_params

FloatArray = NDArray[np.float64]


def member_predictions(seed: int, params: RiskParams, cfg: RiskConfig, duration_s: float,
                       cache: Path | None) -> tuple[dict[str, FloatArray], FloatArray]:
    """Calibrated member means (and the shipped ensemble's) at the valid samples of the
    rollouts of ``seed``, and their labels."""
    runs = rollouts([seed], duration_s, cfg, cache)
    preds = [predictions(r, params, cfg, seed=k) for k, r in enumerate(runs)]
    labels = np.concatenate([r.labels[r.valid] for r in runs]).astype(float)
    return {name: np.concatenate([p[name] for p in preds]) for name in preds[0]}, labels


def mix(weights: Sequence[float], members: Sequence[FloatArray]) -> FloatArray:
    """``sum_m w_m p_m``."""
    out = np.zeros_like(members[0])
    for w, p in zip(weights, members, strict=True):
        out += w * p
    return out


def fit_stack(members: Sequence[FloatArray], y: FloatArray,
              step: float = 0.02) -> tuple[tuple[float, ...], float]:
    """Weights on the simplex (grid ``step``) of least Brier score of ``sum w_m p_m``."""
    ticks = np.round(np.arange(0.0, 1.0 + 1e-9, step), 10)
    best: tuple[tuple[float, ...], float] | None = None
    for w in itertools.product(ticks.tolist(), repeat=len(members)):
        if abs(sum(w) - 1.0) > 1e-9:
            continue
        score = brier(mix(w, members), y)
        if best is None or score < best[1]:
            best = (tuple(float(v) for v in w), score)
    assert best is not None
    return best


def scores(p: FloatArray, y: FloatArray) -> dict[str, float]:
    return {"auroc": auroc(p, y), "brier": brier(p, y), "ece": ece(p, y)}


def ablation(params: RiskParams, cfg: RiskConfig, validation_seed: int, test_seed: int,
             duration_s: float, cache: Path | None,
             plots: Path | None = None) -> dict[str, Any]:
    """The report described in the module docstring (``plots``: also draw the held-out
    reliability diagram there)."""
    val, yv = member_predictions(validation_seed, params, cfg, duration_s, cache)
    test, yt = member_predictions(test_seed, params, cfg, duration_s, cache)
    if plots is not None:
        from rarl_safe.risk.offline.reliability_plots import reliability_png

        reliability_png(plots / "reliability_sumo.png",
                        f"SUMO, held-out seed {test_seed} (3 families x 3 demands)", yt,
                        {"ensemble": test["ensemble"],
                         **{f"{m} alone": test[m] for m in MODEL_NAMES}})
    report: dict[str, Any] = {
        "validation_seed": validation_seed, "test_seed": test_seed,
        "validation_samples": int(yv.size), "test_samples": int(yt.size),
        "test_positive_rate": float(yt.mean()),
        "alone": {m: {**scores(test[m], yt), "validation_brier": brier(val[m], yv)}
                  for m in MODEL_NAMES},
        "shipped_ensemble": {"weights": params.ensemble_weights.tolist(),
                             **scores(test["ensemble"], yt)},
        "stacks": {}}
    for names in (MODEL_NAMES, *itertools.combinations(MODEL_NAMES, 2)):
        weights, val_brier = fit_stack([val[n] for n in names], yv)
        p = mix(weights, [test[n] for n in names])
        without = [m for m in MODEL_NAMES if m not in names]
        key = "all" if not without else f"without_{without[0]}"
        report["stacks"][key] = {"members": list(names), "weights": list(weights),
                                 "validation_brier": val_brier, **scores(p, yt)}
    return report


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rarl_safe.risk.offline.ablation",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=None)
    parser.add_argument("--out", type=Path, default=Path("runs") / "risk_eval" / "ablation.json")
    parser.add_argument("--duration-s", type=float, default=180.0)
    parser.add_argument("--validation-seed", type=int, default=2)
    parser.add_argument("--test-seed", type=int, default=3)
    parser.add_argument("--plots", type=Path, default=None,
                        help="folder for the reliability diagram of the held-out rollouts "
                             "(reliability_sumo.png)")
    args = parser.parse_args(argv)
    stamp = run_stamp()  # the code that runs: taken before it does
    report = ablation(load_default_params(), RiskConfig(), args.validation_seed,
                      args.test_seed, args.duration_s, args.cache, args.plots)
    report["run"] = stamp
    write_json(report, args.out)
    print(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""``risk-eval``: collect labelled SUMO rollouts, (re)fit the models, score them on held-out seeds.

Writes ``metrics.json`` to ``--out`` (per model: ``auroc``, ``brier``, ``ece``; the
thresholded-TTC baseline under ``ttc_baseline``; reliability-diagram data; ``calibration``,
the sequence-calibration search; ``context``, the context recogniser's accuracy and confusion
matrices; ``replay``, the metrics on recorded NGSIM scenes when ``--replay-data`` is given),
the fitted ``risk_params.json`` and, when matplotlib is installed, ``reliability.png``.
``--refit`` also replaces the shipped
parameters (``rarl_safe/risk/data/risk_params.json``, ``context_params.json``).
``--cache DIR`` keeps the rollouts as ``.npz`` files. The AVs change lanes by the reference MOBIL
decision unless ``--no-mobil``. Wire into the CLI as ``main(argv)``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import RiskConfig
from rarl_safe.risk.context import CONTEXT_PARAMS_FILE
from rarl_safe.risk.estimate import MODEL_NAMES
from rarl_safe.risk.estimator import RiskEstimator
from rarl_safe.risk.features import FEATURE_NAMES
from rarl_safe.risk.offline.collect import Rollout, collect_rollout
from rarl_safe.risk.offline.context_eval import context_metrics
from rarl_safe.risk.offline.fit import fit_params
from rarl_safe.risk.offline.metrics import auroc, brier, ece, reliability
from rarl_safe.risk.offline.sequence_calibration import fit_sequence_calibration
from rarl_safe.risk.params import DEFAULT_PARAMS_FILE, RiskParams

FloatArray = NDArray[np.float64]
SCENARIOS = ("highway-merge-v0", "intersection-v0", "roundabout-v0")
DEMANDS = ("low", "medium", "heavy")
SHIPPED = Path(__file__).resolve().parents[1] / "data" / DEFAULT_PARAMS_FILE


CONTEXT_SHIPPED = SHIPPED.parent / CONTEXT_PARAMS_FILE


def rollouts(seeds: Sequence[int], duration_s: float, cfg: RiskConfig,
             cache: Path | None = None, mobil: bool = True,
             progress: Callable[[int], None] | None = None) -> list[Rollout]:
    """Every scenario x demand x seed; read from / written to ``cache`` when given;
    ``mobil``: the AVs change lanes by the reference MOBIL decision; ``progress(1)`` after
    each rollout."""
    out = []
    for s in SCENARIOS:
        for d in DEMANDS:
            for seed in seeds:
                tag = "_mobil" if mobil else ""
                path = (cache / f"{s}_{d}_seed{seed}_{duration_s:.0f}{tag}.npz" if cache
                        else None)
                if path is not None and path.is_file():
                    out.append(Rollout.load(path))
                else:
                    run = collect_rollout(s, d, seed, duration_s, cfg, mobil=mobil)
                    if path is not None:
                        run.save(path)
                    out.append(run)
                if progress is not None:
                    progress(1)
    return out


def every_member(cfg: RiskConfig) -> RiskConfig:
    """``cfg`` with every member run and reported, whatever its ensemble weight (the
    evaluations score each member)."""
    return replace(cfg, ensemble=replace(cfg.ensemble, update_unweighted_members=True))


def stack(runs: Sequence[Rollout]) -> tuple[FloatArray, NDArray[np.int8]]:
    """(S, F) features and (S,) labels of every valid (step, vehicle) sample."""
    return (np.concatenate([r.features[r.valid] for r in runs]),
            np.concatenate([r.labels[r.valid] for r in runs]))


def predictions(run: Rollout, params: RiskParams, cfg: RiskConfig,
                seed: int) -> dict[str, FloatArray]:
    """Each model's and the ensemble's posterior mean at every valid sample of one rollout,
    running the filters step by step as they would run online."""
    est = RiskEstimator(params, np.random.default_rng(seed), every_member(cfg))
    out = {name: np.zeros(run.present.shape) for name in (*MODEL_NAMES, "ensemble")}
    for t in range(run.present.shape[0]):
        ids, cols = run.step_ids(t)
        res = est.update_features(ids, run.features[t, cols])
        out["ensemble"][t, cols] = res.mean
        for name in MODEL_NAMES:
            out[name][t, cols] = res.members[name].mean
    return {name: arr[run.valid] for name, arr in out.items()}


def scores(p: FloatArray, y: NDArray[np.int8]) -> dict[str, Any]:
    rel = reliability(p, y)
    return {"auroc": auroc(p, y), "brier": brier(p, y), "ece": ece(p, y),
            "reliability": {"mean_predicted": np.nan_to_num(rel.mean_predicted, nan=-1).tolist(),
                            "observed_rate": np.nan_to_num(rel.observed_rate, nan=-1).tolist(),
                            "count": rel.count.tolist()}}


def evaluate(train: Sequence[Rollout], calibration_seed: int, test: Sequence[Rollout],
             cfg: RiskConfig, source: str) -> tuple[RiskParams, dict[str, Any]]:
    """Fit on ``train`` (rollouts of ``calibration_seed`` held out for calibration, and for
    the sequence calibration of the filters and the stacking weights), score on ``test``."""
    x, y = stack(train)
    is_cal = [r.name.endswith(f"seed{calibration_seed}") for r in train]
    held = np.concatenate([np.full(int(r.valid.sum()), c) for r, c in zip(train, is_cal,
                                                                         strict=True)])
    params = fit_params(x, y, FEATURE_NAMES, np.random.default_rng(0), calibration=held,
                        source=source)
    params, search = fit_sequence_calibration(
        [r for r, c in zip(train, is_cal, strict=True) if c], params, cfg)
    preds = [predictions(r, params, cfg, seed=k) for k, r in enumerate(test)]
    labels = np.concatenate([r.labels[r.valid] for r in test])
    metrics: dict[str, Any] = {
        name: scores(np.concatenate([p[name] for p in preds]), labels)
        for name in (*MODEL_NAMES, "ensemble")}
    inv_ttc = np.concatenate([r.features[r.valid][:, 0] for r in test])
    baseline = (inv_ttc > 1.0 / cfg.labels.ttc_threshold_s).astype(float)
    metrics["ttc_baseline"] = scores(baseline, labels)
    metrics["data"] = {"train_samples": int(y.size), "train_positive_rate": float(y.mean()),
                       "test_samples": int(labels.size),
                       "test_positive_rate": float(labels.mean()),
                       "test_rollouts": [r.name for r in test]}
    metrics["calibration"] = search
    return params, metrics


def plot(metrics: dict[str, Any], path: Path) -> bool:
    """The reliability diagram (each model's observed rate against its mean prediction per
    bin, ECE in the legend) over the number of test samples in each bin (log scale: the
    high-probability bins hold few samples, so their points are noisy)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    names = (*MODEL_NAMES, "ensemble")
    fig, (ax, counts) = plt.subplots(2, 1, figsize=(6, 7.5), sharex=True,
                                     gridspec_kw={"height_ratios": (3, 1.3)})
    ax.plot([0, 1], [0, 1], "k:", lw=1, label="perfectly calibrated")
    n_bins = len(metrics[names[-1]]["reliability"]["count"])
    width = 1.0 / n_bins / (len(names) + 1)
    colours = [plt.get_cmap("tab10")(k) for k in range(10)]
    for k, name in enumerate(names):
        rel = metrics[name]["reliability"]
        count = np.asarray(rel["count"])
        keep = count > 0
        ax.plot(np.asarray(rel["mean_predicted"])[keep], np.asarray(rel["observed_rate"])[keep],
                "o-", color=colours[k], ms=4, label=f"{name} (ECE {metrics[name]['ece']:.3f})")
        left = np.arange(n_bins) / n_bins + (k + 0.5) * width
        counts.bar(left, count, width=width, align="edge", color=colours[k])
    data = metrics.get("data", {})
    ax.set(ylabel="observed conflict rate", xlim=(0, 1), ylim=(0, 1),
           title=f"reliability on {data.get('test_samples', '?')} test samples "
                 f"(positive rate {data.get('test_positive_rate', float('nan')):.3f})")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    counts.set(xlabel="predicted conflict probability", ylabel="samples per bin", yscale="log")
    counts.set_xticks(np.linspace(0, 1, n_bins + 1))
    counts.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def write_json(data: dict[str, Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as fh:
        json.dump(data, fh, indent=2)
    os.replace(fh.name, path)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``rarl-safe risk-eval`` (shared by the CLI and :func:`main`)."""
    parser.add_argument("--out", type=Path, default=Path("runs") / "risk_eval",
                        help="folder of metrics.json and reliability.png")
    parser.add_argument("--duration-s", type=float, default=180.0,
                        help="simulated seconds of each rollout")
    parser.add_argument("--train-seeds", type=int, nargs="+", default=[1, 2],
                        help="seeds of the rollouts the models are fitted on")
    parser.add_argument("--test-seeds", type=int, nargs="+", default=[3],
                        help="seeds of the rollouts they are scored on")
    parser.add_argument("--refit", action="store_true",
                        help="replace the shipped parameters with the ones fitted here")
    parser.add_argument("--cache", type=Path, default=None,
                        help="folder to keep the SUMO rollouts in (.npz) and reuse them from")
    parser.add_argument("--context-only", action="store_true",
                        help="fit and score only the context recogniser (with all context "
                             "features and, for comparison, the 13 older ones); --refit then "
                             "replaces only context_params.json")
    parser.add_argument("--no-mobil", action="store_true",
                        help="AVs keep their lane (no reference MOBIL lane changes)")
    parser.add_argument("--replay-data", type=Path, default=None,
                        help="folder with commonroad-ngsim/ (and ngsim-peachtree-sample/): "
                             "also score the models on these recorded scenes")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m rarl_safe.risk.offline.evaluate``: the same as ``rarl-safe risk-eval``."""
    parser = argparse.ArgumentParser(prog="risk-eval", description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


def run(args: argparse.Namespace) -> int:
    """Collect rollouts, fit, evaluate and write ``metrics.json`` (and plots) to ``args.out``."""
    from rarl_safe._progress import StepProgress

    cfg = RiskConfig()
    mobil = not getattr(args, "no_mobil", False)
    count = len(SCENARIOS) * len(DEMANDS) * (len(args.train_seeds) + len(args.test_seeds))
    with StepProgress(count, "SUMO rollouts", "rollout") as bar:
        train = rollouts(args.train_seeds, args.duration_s, cfg, args.cache, mobil, bar.update)
        test = rollouts(args.test_seeds, args.duration_s, cfg, args.cache, mobil, bar.update)
    print("fitting and scoring the risk models ...", file=sys.stderr, flush=True)
    source = (f"SUMO {list(SCENARIOS)} x {list(DEMANDS)}, seeds {args.train_seeds} "
              f"(calibration seed {args.train_seeds[-1]}), {args.duration_s:.0f} s each, "
              f"reference IDM{'' if not mobil else ' + MOBIL'} AVs, labels {cfg.labels}")
    if getattr(args, "context_only", False):
        return run_context_only(args, train, test, source)
    params, metrics = evaluate(train, args.train_seeds[-1], test, cfg, source)
    context_params, metrics["context"] = context_metrics(train, test, SCENARIOS, source)
    if args.replay_data is not None:
        from rarl_safe.risk.offline.evaluate_replay import replay_metrics

        metrics["replay"] = replay_metrics(args.replay_data, params, cfg, args.out)
    write_json(metrics, args.out / "metrics.json")
    params.save(args.out / DEFAULT_PARAMS_FILE)  # the fit, shipped or not
    plotted = plot(metrics, args.out / "reliability.png")
    if args.refit:
        params.save(SHIPPED)
        context_params.save(CONTEXT_SHIPPED)
    for name in (*MODEL_NAMES, "ensemble", "ttc_baseline"):
        m = metrics[name]
        print(f"{name:13s} auroc {m['auroc']:.3f}  brier {m['brier']:.4f}  ece {m['ece']:.4f}")
    print(json.dumps(metrics["data"]))
    print(f"context accuracy {metrics['context']['accuracy']:.3f} "
          f"(per family {json.dumps(metrics['context']['accuracy_by_family'])})")
    print(f"wrote {args.out / 'metrics.json'}" + (" and reliability.png" if plotted else ""))
    return 0


def run_context_only(args: argparse.Namespace, train: Sequence[Rollout],
                     test: Sequence[Rollout], source: str) -> int:
    """``--context-only``: the recogniser on every recorded context feature, and on the 13
    features of the earlier recognisers (same rollouts), to ``metrics.json`` under
    ``context`` and ``context_legacy_features``; the fit is also kept as
    ``context_params.json`` in ``--out`` (``--refit``: and replaces the shipped one)."""
    from rarl_safe.risk.context_features import LEGACY_CONTEXT_FEATURE_NAMES

    params, metrics = context_metrics(train, test, SCENARIOS, source)
    _, legacy = context_metrics(train, test, SCENARIOS, source, LEGACY_CONTEXT_FEATURE_NAMES)
    write_json({"context": metrics, "context_legacy_features": legacy},
               args.out / "metrics.json")
    params.save(args.out / CONTEXT_PARAMS_FILE)
    if args.refit:
        params.save(CONTEXT_SHIPPED)
    for name, m in (("all features", metrics), ("13 older features", legacy)):
        recall = m["recall"]["roundabout_entry"]
        print(f"context ({name}): accuracy {m['accuracy']:.3f}, roundabout-entry recall "
              f"{recall if recall is None else round(recall, 3)}, per family "
              f"{json.dumps(m['accuracy_by_family'])}")
    print(f"wrote {args.out / 'metrics.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Rebuild every aggregate file of a sweep directory from its finished runs.

Reads only ``DIR/runs/*/result.json`` (present = finished; contract C2) and writes, each file
atomically:

* ``DIR/runs/<run-id>/metrics.json`` and ``metrics.csv``: the run's tidy record: spec, full
  method config, package versions, git revision, wall time and every metric;
* ``DIR/results.csv``: one row per run and metric;
* ``DIR/tables/table3_overall``, ``table4_per_scenario``, ``table5_macro`` (``.md``, ``.csv``);
* ``DIR/plots/*.png`` (:mod:`rarl_safe.experiments.plots`);
* ``DIR/README.md``: the seed's claims with verdicts, what the shield changes, the sanity
  reference, recognition and stability (:mod:`rarl_safe.experiments.readme`);
* ``DIR/report.html``: one self-contained page of the tables, the plots and links to any
  clips (:mod:`rarl_safe.experiments.html_report`).

Failed runs (``DIR/failures.json``) and runs of the last grid without a result are named in
every table's header, so a missing run is visible rather than silently averaged away.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.experiments import plots as figures
from rarl_safe.experiments._io import read_json, write_csv_atomic, write_json_atomic
from rarl_safe.experiments.html_report import write_html_report
from rarl_safe.experiments.metrics import METRICS, pool, run_counts
from rarl_safe.experiments.paired import iqm_table, paired_comparisons, write_paired_tests
from rarl_safe.experiments.profiles import REFERENCE_METHOD, REFERENCE_SHIELD
from rarl_safe.experiments.readme import write_readme
from rarl_safe.experiments.stages import SCRATCH_DIR
from rarl_safe.experiments.stats import LEVEL
from rarl_safe.experiments.sweep import BUDGET_FIELDS
from rarl_safe.experiments.tables import RunRecord, build_tables, variant_label, write_table
from rarl_safe.experiments.worker import RESULT_NAME

REQUIRED_KEYS = ("spec", "config", "versions", "git_revision", "evaluations", "train_log")
SPEC_KEYS = ("method", "scenario", "demand", "shield", "seed")


@dataclass
class ReportSummary:
    """What :func:`build_report` wrote."""

    runs: int
    tables: list[Path] = field(default_factory=list)
    plots: list[Path] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    failed: list[str] = field(default_factory=list)
    html: Path | None = None
    readme: Path | None = None


def load_results(out_dir: Path) -> dict[str, dict[str, Any]]:
    """run id -> result dict of every finished run, checked for the C2 keys and one budget."""
    results: dict[str, dict[str, Any]] = {}
    for path in sorted((out_dir / "runs").glob(f"*/{RESULT_NAME}")):
        result = read_json(path)  # names the file when it does not parse
        if not isinstance(result, dict):
            raise ValueError(f"{path}: not a run result (a JSON {type(result).__name__})")
        missing = [k for k in REQUIRED_KEYS if k not in result]
        missing += [f"spec.{k}" for k in SPEC_KEYS if k not in result.get("spec", {})]
        if missing:
            raise ValueError(f"{path} lacks {missing} (contract C2)")
        if not result["evaluations"]:
            raise ValueError(f"{path} has no evaluations")
        results[path.parent.name] = result
    budgets = {
        json.dumps({f: r["spec"].get(f) for f in BUDGET_FIELDS}, sort_keys=True): run_id
        for run_id, r in results.items()
    }
    if len(budgets) > 1:
        raise ValueError(
            f"{out_dir} mixes runs of different budgets ({sorted(budgets)}, e.g. runs "
            f"{sorted(budgets.values())}); report each profile from its own directory"
        )
    return results


def _records(results: Mapping[str, Mapping[str, Any]]) -> dict[str, RunRecord]:
    out = {}
    for run_id, result in results.items():
        spec = result["spec"]
        out[run_id] = RunRecord(
            run_id=run_id, method=spec["method"], scenario=spec["scenario"],
            demand=spec["demand"], shield=bool(spec["shield"]), seed=int(spec["seed"]),
            values=run_counts(result),
        )
    return out


def _write_run_files(
    run_dir: Path, result: Mapping[str, Any], metrics: Mapping[str, float]
) -> None:
    record = {
        "run_id": run_dir.name,
        "spec": result["spec"],
        "config": result["config"],
        "versions": result["versions"],
        "git_revision": result["git_revision"],
        "wall_s": result.get("wall_s"),
        "evaluations": len(result["evaluations"]),
        "metrics": dict(metrics),
    }
    write_json_atomic(run_dir / "metrics.json", record)
    def cell(value: Any) -> Any:
        return json.dumps(value) if isinstance(value, dict | list) else value

    rows: list[tuple[str, str, Any]] = [
        ("meta", "run_id", run_dir.name),
        ("meta", "git_revision", result["git_revision"]),
        ("meta", "wall_s", result.get("wall_s")),
    ]
    rows += [("spec", k, cell(v)) for k, v in result["spec"].items()]
    rows += [("config", k, cell(v)) for k, v in result["config"].items()]
    rows += [("version", k, v) for k, v in result["versions"].items()]
    rows += [("metric", k, v) for k, v in metrics.items()]
    write_csv_atomic(run_dir / "metrics.csv", ("kind", "key", "value"), rows)


def _pending_and_failed(out_dir: Path, finished: set[str]) -> tuple[list[str], list[str]]:
    failed: list[str] = []
    missing: list[str] = []
    failures = out_dir / "failures.json"
    if failures.exists():
        failed = sorted(f["run_id"] for f in read_json(failures))
    sweep = out_dir / "sweep.json"
    if sweep.exists():
        grid = [r["run_id"] for r in read_json(sweep)["runs"]]
        missing = sorted(set(grid) - finished - set(failed))
    return missing, sorted(set(failed) - finished)


def build_report(
    out_dir: Path, *, seed: int = 0, n_boot: int = 2000,
    reference: tuple[str, bool] = (REFERENCE_METHOD, REFERENCE_SHIELD), plots: bool = True,
) -> ReportSummary:
    """Write results.csv, per-run tidy files, the tables and (``plots``) the figures."""
    results = load_results(out_dir)
    if not results:
        raise ValueError(f"no finished runs (runs/*/{RESULT_NAME}) under {out_dir}")
    records = _records(results)
    rng = np.random.default_rng(seed)
    rows = []
    for run_id, rec in records.items():
        metrics = pool([rec.values])
        _write_run_files(out_dir / "runs" / run_id, results[run_id], metrics)
        for metric, value in metrics.items():
            rows.append((run_id, rec.method, rec.scenario, rec.demand, rec.shield, rec.seed,
                         metric, value, results[run_id]["git_revision"]))
    write_csv_atomic(
        out_dir / "results.csv",
        ("run_id", "method", "scenario", "demand", "shield", "seed", "metric", "value",
         "git_revision"),
        rows,
    )
    missing, failed = _pending_and_failed(out_dir, set(results))
    summary = ReportSummary(runs=len(records), missing=missing, failed=failed)
    tables = build_tables(list(records.values()), rng, n_boot=n_boot, reference=reference)
    note = _header_note(results, reference, n_boot, seed, missing, failed)
    for table in tables:
        write_table(table, out_dir / "tables", note)
        summary.tables += [out_dir / "tables" / f"{table.name}.{ext}" for ext in ("md", "csv")]
    # Own stream, so that adding the tests leaves the tables' and plots' resamples as they were.
    test_rng = np.random.default_rng([seed, 1])
    comparisons = paired_comparisons(list(records.values()), test_rng, n_boot=n_boot)
    if comparisons:
        iqms = iqm_table(list(records.values()), test_rng, n_boot=n_boot)
        build_line = note.split("\n\n", 1)[0]  # the run provenance; the rest is Tables 3-5's
        summary.tables += write_paired_tests(comparisons, iqms, out_dir / "tables", build_line)
    if plots:
        _write_plots(out_dir, summary, records, results, tables, rng, n_boot)
    scratch: list[RunRecord] = []
    if (out_dir / SCRATCH_DIR / "runs").is_dir():
        scratch = list(_records(load_results(out_dir / SCRATCH_DIR)).values())
    summary.readme = write_readme(out_dir, list(records.values()), results, scratch=scratch,
                                  seed=seed, n_boot=n_boot)
    summary.html = write_html_report(out_dir)
    return summary


def _write_plots(
    out_dir: Path, summary: ReportSummary, records: Mapping[str, RunRecord],
    results: Mapping[str, Mapping[str, Any]], tables: Sequence[Any], rng: np.random.Generator,
    n_boot: int,
) -> None:
    plots_dir = out_dir / "plots"
    recs = list(records.values())
    figures.learning_curves(recs, results, plots_dir / "learning_curves.png", rng, n_boot)
    figures.frontier(tables[0], plots_dir / "frontier.png")
    figures.per_scenario_bars(tables[1], plots_dir / "per_scenario.png")
    figures.recognition(tables[1], plots_dir / "recognition.png")
    summary.plots = [plots_dir / f for f in
                     ("learning_curves.png", "frontier.png", "per_scenario.png", "recognition.png")]
    if figures.lambda_trajectories(recs, results, plots_dir / "lambda.png", rng, n_boot):
        summary.plots.append(plots_dir / "lambda.png")


def _header_note(
    results: Mapping[str, Mapping[str, Any]], reference: tuple[str, bool], n_boot: int,
    seed: int, missing: Sequence[str], failed: Sequence[str],
) -> str:
    any_spec = next(iter(results.values()))["spec"]
    budget = ", ".join(f"{f} {any_spec.get(f)}" for f in BUDGET_FIELDS)
    revisions = sorted({str(r["git_revision"]) for r in results.values()})
    lines = [
        f"Built by `rarl-safe report` from {len(results)} finished runs (`runs/*/result.json`); "
        f"budget per run: {budget}; git revision(s): {', '.join(revisions)}.",
        "",
        f"Each figure: mean over training seeds [{100 * LEVEL:.0f} % percentile bootstrap "
        f"interval over seeds, {n_boot} resamples, generator seed {seed}]; no interval with one "
        "seed. Metrics from each run's final evaluation (fixed evaluation seeds). Reference: "
        f"**{variant_label(*reference)} (shield {'on' if reference[1] else 'off'})**; "
        "reduction = 1 - value / reference, paired by seed (+30 % = 30 % fewer than the "
        "reference); convergence ratio = env steps to 90 % of the way to the final return / "
        "the reference's. Definitions: docs/compare.md.",
    ]
    if failed:
        lines += ["", f"**Failed runs, not in the figures ({len(failed)}):** " + ", ".join(failed)]
    if missing:
        lines += ["", f"**Runs of the grid not finished ({len(missing)}):** " + ", ".join(missing)]
    names = ", ".join(f"`{m}`" for m in METRICS)
    lines += ["", f"Metric keys in the CSV: {names}."]
    return "\n".join(lines)

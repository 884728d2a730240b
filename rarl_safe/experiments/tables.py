"""Tables 3 (overall), 4 (per scenario) and 5 (macro averages), built from per-run metrics.

Every figure is first computed per training seed, then averaged over seeds with a 95 %
percentile bootstrap interval over seeds (:mod:`rarl_safe.experiments.stats`):

* Table 3, overall: per seed, all of a variant's runs (every scenario and demand) pooled with
  :func:`rarl_safe.experiments.metrics.pool` (collision rates as ratios of sums).
* Table 4, per scenario: per seed, the variant's runs of that scenario (all demands) pooled.
* Table 5, macro average: per seed, the unweighted mean over scenario families of the Table 4
  per-seed figures, so every family weighs the same whatever its traffic.

A variant is (method, shield on/off). Relative figures compare with the named reference
(``mappo`` without the shield) seed by seed: ``reduction = 1 - value / reference`` for the
collision and cost figures (+0.30 = 30 % fewer than the reference) and
``convergence ratio = steps / reference steps``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.experiments._io import write_csv_atomic, write_text_atomic
from rarl_safe.experiments.metrics import METRICS, pool
from rarl_safe.experiments.profiles import METHODS, REFERENCE_METHOD, REFERENCE_SHIELD
from rarl_safe.experiments.stats import Estimate, bootstrap_mean, bootstrap_paired, ratio, reduction

#: Figures stated relative to the reference as a reduction.
REDUCED = (
    "collisions_per_episode", "at_fault_collisions_per_episode", "collisions_per_mvkm",
    "cost_mean",
)
SAFETY = (
    "collisions_per_episode", "controlled_collisions_per_episode",
    "at_fault_collisions_per_episode", "collisions_per_mvkm",
    "at_fault_collisions_per_mvkm", "cost_mean", "constraint_violation_rate",
    "intervention_rate", "fallback_steps_per_episode",
)
EFFICIENCY = (
    "throughput_veh_per_h", "mean_speed_mps", "travel_time_s", "context_accuracy",
    "context_majority_rate", "context_recogniser_accuracy",
    "return_final", "convergence_env_steps", "convergence_ratio", "stability_return_var",
    "stability_step_reward_var",
)
PER_SCENARIO = (
    "collisions_per_episode", "at_fault_collisions_per_episode", "collisions_per_mvkm",
    "cost_mean", "intervention_rate", "throughput_veh_per_h", "context_accuracy",
    "context_majority_rate", "context_recogniser_accuracy",
    "return_final", "reduction_collisions_per_episode",
)


@dataclass(frozen=True)
class RunRecord:
    """One finished run: its grid coordinates and its per-run values (``run_counts``)."""

    run_id: str
    method: str
    scenario: str
    demand: str
    shield: bool
    seed: int
    values: Mapping[str, float]


Variant = tuple[str, bool]
SeedTable = dict[int, dict[str, float]]  # seed -> metric -> value


def variant_label(method: str, shield: bool) -> str:
    """``"mappo-l + shield"`` or ``"mappo-l"``."""
    return f"{method} + shield" if shield else method


def figure_label(name: str) -> str:
    """Column header of a figure."""
    if name.startswith("reduction_"):
        return f"reduction in {METRICS[name[len('reduction_'):]].label}"
    if name == "convergence_ratio":
        return "convergence ratio"
    return METRICS[name].label


def _variant_order(variants: Iterable[Variant]) -> list[Variant]:
    rank = {m: i for i, m in enumerate(METHODS)}
    return sorted(set(variants), key=lambda v: (rank.get(v[0], len(rank)), v[0], not v[1]))


GroupedSeeds = dict[tuple[Any, ...], SeedTable]


def seed_values(records: Sequence[RunRecord], by_scenario: bool) -> GroupedSeeds:
    """Pooled metrics per (scenario?, method, shield) group and seed."""
    groups: dict[tuple[Any, ...], dict[int, list[Mapping[str, float]]]] = {}
    for r in records:
        key = (r.scenario, r.method, r.shield) if by_scenario else (r.method, r.shield)
        groups.setdefault(key, {}).setdefault(r.seed, []).append(r.values)
    return {k: {s: pool(v) for s, v in by_seed.items()} for k, by_seed in groups.items()}


def macro_values(per_scenario: GroupedSeeds) -> GroupedSeeds:
    """Per (method, shield) and seed: the mean over scenarios of the per-scenario figures."""
    collected: dict[tuple[Any, ...], dict[int, list[dict[str, float]]]] = {}
    for (_scenario, method, shield), by_seed in per_scenario.items():
        for seed, values in by_seed.items():
            collected.setdefault((method, shield), {}).setdefault(seed, []).append(values)
    out: GroupedSeeds = {}
    for key, seed_rows in collected.items():
        out[key] = {seed: _mean_rows(rows) for seed, rows in seed_rows.items()}
    return out


def _mean_rows(rows: Sequence[Mapping[str, float]]) -> dict[str, float]:
    out = {}
    for metric in METRICS:
        vals = np.array([row[metric] for row in rows], dtype=float)
        finite = vals[np.isfinite(vals)]
        out[metric] = float(finite.mean()) if finite.size else math.nan
    return out


def _aligned(a: SeedTable, b: SeedTable, metric: str) -> tuple[np.ndarray, np.ndarray]:
    seeds = sorted(set(a) & set(b))
    return (
        np.array([a[s][metric] for s in seeds], dtype=float),
        np.array([b[s][metric] for s in seeds], dtype=float),
    )


def estimate_row(
    values: SeedTable, reference: SeedTable | None, rng: np.random.Generator, n_boot: int
) -> dict[str, Estimate]:
    """Every figure of one table row."""
    seeds = sorted(values)
    row = {
        m: bootstrap_mean(np.array([values[s][m] for s in seeds]), rng, n_boot=n_boot)
        for m in METRICS
    }
    nan = Estimate(math.nan, math.nan, math.nan, 0)
    for m in REDUCED:
        row[f"reduction_{m}"] = nan
    row["convergence_ratio"] = nan
    if reference is not None:
        for m in REDUCED:
            x, y = _aligned(values, reference, m)
            row[f"reduction_{m}"] = bootstrap_paired(x, y, reduction, rng, n_boot=n_boot)
        x, y = _aligned(values, reference, "convergence_env_steps")
        row["convergence_ratio"] = bootstrap_paired(x, y, ratio, rng, n_boot=n_boot)
    return row


@dataclass(frozen=True)
class Table:
    """A built table: key columns plus figures per row."""

    name: str
    title: str
    key_columns: tuple[str, ...]
    rows: list[tuple[tuple[Any, ...], int, dict[str, Estimate]]]  # (keys, n_seeds, figures)
    groups: tuple[tuple[str, tuple[str, ...]], ...]  # (heading, figures) for Markdown
    reference: Variant = (REFERENCE_METHOD, REFERENCE_SHIELD)


def build_tables(
    records: Sequence[RunRecord], rng: np.random.Generator, *, n_boot: int,
    reference: Variant = (REFERENCE_METHOD, REFERENCE_SHIELD),
) -> list[Table]:
    """Tables 3, 4 and 5 (in this order), each figure with its bootstrap interval."""
    overall = seed_values(records, by_scenario=False)
    scenario = seed_values(records, by_scenario=True)
    macro = macro_values(scenario)
    groups = (
        ("Safety", SAFETY),
        ("Relative to the reference", tuple(f"reduction_{m}" for m in REDUCED)),
        ("Efficiency and learning", EFFICIENCY),
    )
    tables = []
    for name, title, seeds_by_key in (
        ("table3_overall", "Table 3: overall (all scenarios and demands pooled)", overall),
        ("table5_macro", "Table 5: macro average over scenario families", macro),
    ):
        rows: list[tuple[tuple[Any, ...], int, dict[str, Estimate]]] = []
        for method, shield in _variant_order(seeds_by_key):
            values = seeds_by_key[(method, shield)]
            est = estimate_row(values, seeds_by_key.get(reference), rng, n_boot)
            rows.append(((method, "on" if shield else "off"), len(values), est))
        tables.append(Table(name, title, ("method", "shield"), rows, groups, reference))
    rows = []  # reused for Table 4
    for scen in sorted({k[0] for k in scenario}):
        variants = _variant_order((k[1], k[2]) for k in scenario if k[0] == scen)
        ref = scenario.get((scen, *reference))
        for method, shield in variants:
            values = scenario[(scen, method, shield)]
            est = estimate_row(values, ref, rng, n_boot)
            rows.append(((scen, method, "on" if shield else "off"), len(values), est))
    per_scen = Table(
        "table4_per_scenario", "Table 4: per scenario family (demands pooled)",
        ("scenario", "method", "shield"), rows, (("Per scenario", PER_SCENARIO),), reference,
    )
    return [tables[0], per_scen, tables[1]]


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "–"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    return f"{x:.3g}"


def format_estimate(name: str, est: Estimate) -> str:
    """Markdown cell: ``value [low, high]`` (reductions in percent)."""
    if name.startswith("reduction_"):
        if not math.isfinite(est.value):
            return "–"
        cell = f"{100 * est.value:+.0f} %"
        if math.isfinite(est.low):
            cell += f" [{100 * est.low:+.0f}, {100 * est.high:+.0f}]"
        return cell
    cell = _fmt(est.value)
    if math.isfinite(est.low):
        cell += f" [{_fmt(est.low)}, {_fmt(est.high)}]"
    return cell


def _relative(name: str) -> bool:
    return name.startswith("reduction_") or name == "convergence_ratio"


def table_figures(table: Table) -> list[str]:
    """Every figure of the table, in column order."""
    return [f for _, figures in table.groups for f in figures]


def write_table(table: Table, tables_dir: Path, header_note: str) -> None:
    """``tables_dir/<name>.csv`` (value and bounds per figure) and ``<name>.md``."""
    figures = table_figures(table)
    header = [*table.key_columns, "n_seeds"]
    for f in figures:
        header += [f, f"{f}_ci_low", f"{f}_ci_high"]
    csv_rows = []
    for keys, n_seeds, est in table.rows:
        row: list[Any] = [*keys, n_seeds]
        for f in figures:
            row += [est[f].value, est[f].low, est[f].high]
        csv_rows.append(row)
    write_csv_atomic(tables_dir / f"{table.name}.csv", header, csv_rows)
    lines = [f"# {table.title}", "", header_note, ""]
    for heading, group in table.groups:
        cols = [*table.key_columns, "seeds", *(figure_label(f) for f in group)]
        lines += [f"## {heading}", "", "| " + " | ".join(cols) + " |"]
        lines.append("|" + "|".join("---" for _ in cols) + "|")
        ref_keys = (table.reference[0], "on" if table.reference[1] else "off")
        for keys, n_seeds, est in table.rows:
            cells = [*(str(k) for k in keys), str(n_seeds)]
            is_ref = tuple(keys[-2:]) == ref_keys
            cells += [
                "(reference)" if is_ref and _relative(f) else format_estimate(f, est[f])
                for f in group
            ]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    write_text_atomic(tables_dir / f"{table.name}.md", "\n".join(lines))

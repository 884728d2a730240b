"""Paired tests of each RARL variant against each baseline, and interquartile means.

The unit is one (training seed, scenario family) cell: a variant's runs of that family and
seed (every demand) pooled with :func:`rarl_safe.experiments.metrics.pool`, exactly as in
Table 4. A RARL variant and a baseline with the same shield setting are paired on the cells
both have. Per metric the family of tests is every (RARL variant, baseline, shield) row, and
Holm's correction runs over that family; a difference is *significant* when its
Holm-adjusted sign-flip p-value is below ``ALPHA``. The Wilcoxon signed-rank p-value (not
corrected) stands beside it as a check on the permutation test. Effect sizes: the mean paired
difference with a bootstrap interval, the same relative to the baseline's mean, Cohen's d_z
and the matched-pairs rank-biserial correlation (docs/compare.md, "Statistics").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rarl_safe.experiments._io import write_csv_atomic, write_text_atomic
from rarl_safe.experiments.inference import (
    cohens_dz,
    holm,
    iqm_bootstrap,
    paired_differences,
    rank_biserial,
    sign_flip_test,
    wilcoxon_p,
)
from rarl_safe.experiments.metrics import METRICS
from rarl_safe.experiments.stats import Estimate, bootstrap_mean
from rarl_safe.experiments.tables import GroupedSeeds, RunRecord, seed_values, variant_label

ALPHA = 0.05
RARL_METHODS: tuple[str, ...] = ("drarl", "rarl-ac")
BASELINES: tuple[str, ...] = ("mappo-l", "macpo", "biac", "mappo")
#: Metrics tested, in table order.
TESTED: tuple[str, ...] = (
    "at_fault_collisions_per_episode", "collisions_per_episode", "cost_mean",
    "throughput_veh_per_h", "mean_speed_mps", "context_accuracy", "return_final",
    "convergence_env_steps", "stability_return_var", "stability_step_reward_var",
)


@dataclass(frozen=True)
class PairedComparison:
    """One paired test: ``method`` against ``baseline`` on ``metric``, same shield setting."""

    metric: str
    method: str
    baseline: str
    shield: bool
    n_pairs: int
    mean_difference: Estimate
    """Mean of ``method - baseline`` over the pairs, bootstrap interval over pairs."""
    relative_difference: float
    """Mean difference over the baseline's mean on the same pairs (NaN if that is 0)."""
    cohens_dz: float
    rank_biserial: float
    p_sign_flip: float
    p_wilcoxon: float
    p_holm: float
    """Holm-adjusted sign-flip p-value over every row of the same metric."""

    @property
    def significant(self) -> bool:
        """Holm-adjusted p below ``ALPHA``."""
        return math.isfinite(self.p_holm) and self.p_holm < ALPHA

    def verdict(self) -> str:
        """``better`` / ``worse`` (significant, in the metric's direction), else ``n.s.``."""
        if not self.significant:
            return "n.s." if math.isfinite(self.p_holm) else "no test"
        lower_better = METRICS[self.metric].lower_is_better
        if lower_better is None:
            return "higher" if self.mean_difference.value > 0 else "lower"
        improved = (self.mean_difference.value < 0) == lower_better
        return "better" if improved else "worse"


def _cells(grouped: GroupedSeeds, method: str, shield: bool) -> dict[tuple[str, int], dict]:
    out = {}
    for (scenario, m, s), by_seed in grouped.items():
        if m == method and s == shield:
            for seed, values in by_seed.items():
                out[(scenario, seed)] = values
    return out


def paired_comparisons(
    records: Sequence[RunRecord], rng: np.random.Generator, *, n_boot: int = 2000,
    metrics: Sequence[str] = TESTED, methods: Sequence[str] = RARL_METHODS,
    baselines: Sequence[str] = BASELINES,
) -> list[PairedComparison]:
    """Every (metric, RARL variant, baseline, shield) test present in ``records``."""
    grouped = seed_values(records, by_scenario=True)
    shields = sorted({r.shield for r in records})
    rows: list[PairedComparison] = []
    for metric in metrics:
        first = len(rows)
        for shield in shields:
            for method in methods:
                mine = _cells(grouped, method, shield)
                for baseline in baselines:
                    theirs = _cells(grouped, baseline, shield)
                    keys = sorted(set(mine) & set(theirs))
                    if not mine or not theirs:
                        continue
                    x = [mine[k][metric] for k in keys]
                    y = [theirs[k][metric] for k in keys]
                    rows.append(_compare(metric, method, baseline, shield, x, y, rng, n_boot))
        adjusted = holm([r.p_sign_flip for r in rows[first:]])
        for i, p in enumerate(adjusted):
            r = rows[first + i]
            rows[first + i] = PairedComparison(**{**r.__dict__, "p_holm": float(p)})
    return rows


def _compare(
    metric: str, method: str, baseline: str, shield: bool, x: list[float], y: list[float],
    rng: np.random.Generator, n_boot: int,
) -> PairedComparison:
    d = paired_differences(x, y)
    base = np.asarray(y, dtype=float)[np.isfinite(x) & np.isfinite(y)]
    base_mean = float(base.mean()) if base.size else math.nan
    mean_d = bootstrap_mean(d, rng, n_boot=n_boot)
    relative = mean_d.value / base_mean if base_mean not in (0.0,) and math.isfinite(
        base_mean) else math.nan
    return PairedComparison(
        metric=metric, method=method, baseline=baseline, shield=shield, n_pairs=int(d.size),
        mean_difference=mean_d, relative_difference=relative, cohens_dz=cohens_dz(d),
        rank_biserial=rank_biserial(d), p_sign_flip=sign_flip_test(d, rng),
        p_wilcoxon=wilcoxon_p(d), p_holm=math.nan,
    )


def iqm_table(
    records: Sequence[RunRecord], rng: np.random.Generator, *, n_boot: int = 2000,
    metrics: Sequence[str] = TESTED,
) -> dict[tuple[str, bool], dict[str, Estimate]]:
    """Per variant: the interquartile mean over (seed, family) cells, with a bootstrap interval."""
    grouped = seed_values(records, by_scenario=True)
    variants = sorted({(m, s) for (_scen, m, s) in grouped})
    out = {}
    for method, shield in variants:
        cells = _cells(grouped, method, shield)
        out[(method, shield)] = {
            metric: iqm_bootstrap([c[metric] for c in cells.values()], rng, n_boot=n_boot)
            for metric in metrics
        }
    return out


def _g(x: float, digits: int = 3) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{digits}g}"


def write_paired_tests(
    comparisons: Sequence[PairedComparison], iqms: dict[tuple[str, bool], dict[str, Estimate]],
    tables_dir: Path, header_note: str,
) -> list[Path]:
    """``paired_tests.{md,csv}`` and ``iqm.{md,csv}`` under ``tables_dir``."""
    header = ["metric", "method", "baseline", "shield", "n_pairs", "mean_difference",
              "mean_difference_ci_low", "mean_difference_ci_high", "relative_difference",
              "cohens_dz", "rank_biserial", "p_sign_flip", "p_wilcoxon", "p_holm", "verdict"]
    rows = [[c.metric, c.method, c.baseline, "on" if c.shield else "off", c.n_pairs,
             c.mean_difference.value, c.mean_difference.low, c.mean_difference.high,
             c.relative_difference, c.cohens_dz, c.rank_biserial, c.p_sign_flip, c.p_wilcoxon,
             c.p_holm, c.verdict()] for c in comparisons]
    write_csv_atomic(tables_dir / "paired_tests.csv", header, rows)
    lines = ["# Paired tests: RARL variants against each baseline", "", header_note, "",
             f"Pairs: (training seed, scenario family) cells; a verdict is significant at "
             f"{100 * ALPHA:.0f} % after Holm's correction over the rows of the same metric "
             "(sign-flip permutation test, exact up to 14 pairs); `n.s.` = not significant. Mean "
             "difference = method - baseline, with a 95 % percentile bootstrap interval over "
             "the pairs; relative = mean difference / the baseline's mean; d_z = mean / sd of "
             "the differences; rank-biserial in [-1, 1]. Definitions: docs/compare.md.", ""]
    for metric in dict.fromkeys(c.metric for c in comparisons):
        lines += [f"## {METRICS[metric].label}", "",
                  "| method | baseline | shield | pairs | mean difference [95 % CI] | "
                  "relative | d_z | rank-biserial | p (sign flip) | p (Wilcoxon) | p (Holm) | "
                  "verdict |", "|" + "---|" * 12]
        for c in (c for c in comparisons if c.metric == metric):
            md = c.mean_difference
            ci = f" [{_g(md.low)}, {_g(md.high)}]" if math.isfinite(md.low) else ""
            rel = "–" if not math.isfinite(c.relative_difference) else (
                f"{100 * c.relative_difference:+.0f} %")
            lines.append(
                f"| {c.method} | {c.baseline} | {'on' if c.shield else 'off'} | {c.n_pairs} | "
                f"{_g(md.value)}{ci} | {rel} | {_g(c.cohens_dz, 2)} | "
                f"{_g(c.rank_biserial, 2)} | {_g(c.p_sign_flip, 2)} | "
                f"{_g(c.p_wilcoxon, 2)} | {_g(c.p_holm, 2)} | {c.verdict()} |")
        lines.append("")
    write_text_atomic(tables_dir / "paired_tests.md", "\n".join(lines))

    iqm_header = ["method", "shield"]
    for m in TESTED:
        iqm_header += [m, f"{m}_ci_low", f"{m}_ci_high", f"{m}_n"]
    iqm_rows = []
    md_lines = ["# Interquartile mean over (seed, family) cells", "", header_note, "",
                "Each figure: the mean of the middle 50 % of a variant's (training seed, "
                "scenario family) cells [95 % percentile bootstrap interval over the cells].", "",
                "| variant | " + " | ".join(METRICS[m].label for m in TESTED) + " |",
                "|" + "---|" * (len(TESTED) + 1)]
    for (method, shield), figures in iqms.items():
        row: list[object] = [method, "on" if shield else "off"]
        cells = []
        for m in TESTED:
            e = figures[m]
            row += [e.value, e.low, e.high, e.n]
            ci = f" [{_g(e.low)}, {_g(e.high)}]" if math.isfinite(e.low) else ""
            cells.append(f"{_g(e.value)}{ci}")
        iqm_rows.append(row)
        md_lines.append(f"| {variant_label(method, shield)} | " + " | ".join(cells) + " |")
    write_csv_atomic(tables_dir / "iqm.csv", iqm_header, iqm_rows)
    write_text_atomic(tables_dir / "iqm.md", "\n".join(md_lines) + "\n")
    return [tables_dir / f for f in ("paired_tests.md", "paired_tests.csv", "iqm.md", "iqm.csv")]

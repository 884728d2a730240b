"""``DIR/README.md``: what a comparison found, in words and tables, from its stored results.

Sections (every figure computed here from ``runs/*/result.json``, ``reference/runs`` and
``scratch/runs``; nothing typed in):

* provenance: command, profile, budget, git revision(s), runs and wall time (``summary.json``);
* what the run can and cannot conclude: seeds, pairs, the smallest p-value a paired test can
  reach after Holm's correction with that many pairs, and whether any can be significant;
* the seed's claims (:mod:`rarl_safe.experiments.claims`), verdicts by the documented rule;
* what came out: per method, what the shield changes (shield on - off, paired by seed, macro
  over families, with a bootstrap interval);
* the sanity reference: the built-in controller on the same evaluation seeds beside every
  learned result, per family and shield setting;
* scenario recognition: the learned heads against the majority-class rate and the dedicated
  recogniser; learning stability: eq. 18 beside the evaluation-return variance;
* the from-scratch arm against the warm-started runs, when there is one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.experiments._io import read_json, write_text_atomic
from rarl_safe.experiments.claims import (
    MIN_SEEDS,
    check_claims,
    claims_markdown,
    verdict_counts,
)
from rarl_safe.experiments.inference import EXACT_MAX_PATTERNS
from rarl_safe.experiments.metrics import METRICS, run_metrics
from rarl_safe.experiments.paired import ALPHA, BASELINES, RARL_METHODS
from rarl_safe.experiments.stats import Estimate, bootstrap_mean, bootstrap_paired
from rarl_safe.experiments.tables import (
    RunRecord,
    _variant_order,
    macro_values,
    seed_values,
    variant_label,
)

SHIELD_EFFECTS = ("collisions_per_episode", "at_fault_collisions_per_episode",
                  "throughput_veh_per_h", "mean_speed_mps", "return_final", "intervention_rate")
REFERENCE_FIGURES = ("collisions_per_episode", "at_fault_collisions_per_episode",
                     "throughput_veh_per_h", "mean_speed_mps")
RECOGNITION = ("context_accuracy", "context_majority_rate", "context_recogniser_accuracy")
STABILITY = ("stability_step_reward_var", "stability_return_var", "convergence_env_steps")


def _g(x: float) -> str:
    return "–" if not math.isfinite(x) else (f"{x:,.0f}" if abs(x) >= 1000 else f"{x:.3g}")


def _cell(e: Estimate) -> str:
    if not math.isfinite(e.value):
        return "–"
    return _g(e.value) + (f" [{_g(e.low)}, {_g(e.high)}]" if math.isfinite(e.low) else "")


def smallest_holm_p(n_pairs: int, rows: int) -> float:
    """Smallest Holm-adjusted two-sided sign-flip p with ``n_pairs`` pairs over ``rows`` tests
    (exact test: ``2 / 2^n``; the Monte Carlo one beyond 14 pairs: ``1 / (20,000 + 1)``)."""
    if n_pairs < 2:
        return math.nan
    p = 2.0 / 2.0 ** n_pairs if (1 << n_pairs) <= EXACT_MAX_PATTERNS else 1.0 / 20_001
    return min(1.0, rows * p)


def _power(records: Sequence[RunRecord]) -> list[str]:
    seeds = sorted({r.seed for r in records})
    families = sorted({r.scenario for r in records})
    shields = {r.shield for r in records}
    methods = {r.method for r in records}
    rows = len(shields) * sum(m in methods for m in RARL_METHODS) * sum(
        b in methods for b in BASELINES)
    n = len(seeds) * len(families)
    p = smallest_holm_p(n, max(rows, 1))
    lines = ["## What this run can and cannot conclude", "",
             f"{len(seeds)} training seed(s) x {len(families)} scenario famil"
             f"{'y' if len(families) == 1 else 'ies'}: {n} (seed, family) pairs per paired test, "
             f"{rows} tests per metric under Holm's correction."]
    if not math.isfinite(p):
        lines.append("With fewer than two pairs there is no paired test and no interval: "
                     "**no conclusion about the methods.**")
    elif p >= ALPHA:
        lines.append(f"The smallest Holm-adjusted p these pairs can give is {p:.2g} >= "
                     f"{ALPHA}: **no difference between methods can be significant here**, "
                     "whatever the data; the intervals below are over "
                     f"{len(seeds)} seed(s) and read as a first look only.")
    else:
        lines.append(f"The smallest Holm-adjusted p these pairs can give is {p:.2g} < {ALPHA}, "
                     "so a consistent difference can be significant "
                     "(`tables/paired_tests.md` says which are).")
    return [*lines, ""]


def _shield_effects(records: Sequence[RunRecord], rng: np.random.Generator,
                    n_boot: int) -> list[str]:
    macro = macro_values(seed_values(records, by_scenario=True))
    methods = [m for m, _ in _variant_order(macro)]
    lines = ["## What came out: what the shield changes, method by method", "",
             "Shield on minus shield off, per training seed (macro average over families), "
             "mean over seeds [95 % bootstrap interval over seeds].", "",
             "| method | " + " | ".join(METRICS[m].label for m in SHIELD_EFFECTS) + " |",
             "|" + "---|" * (len(SHIELD_EFFECTS) + 1)]
    sentences = []
    for method in dict.fromkeys(methods):
        on, off = macro.get((method, True)), macro.get((method, False))
        if not on or not off:
            continue
        seeds = sorted(set(on) & set(off))
        cells = []
        for m in SHIELD_EFFECTS:
            d = np.array([on[s][m] - off[s][m] for s in seeds])
            cells.append(_cell(bootstrap_mean(d, rng, n_boot=n_boot)))
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
        c_on = float(np.nanmean([on[s]["collisions_per_episode"] for s in seeds]))
        c_off = float(np.nanmean([off[s]["collisions_per_episode"] for s in seeds]))
        t_on = float(np.nanmean([on[s]["throughput_veh_per_h"] for s in seeds]))
        t_off = float(np.nanmean([off[s]["throughput_veh_per_h"] for s in seeds]))
        sentences.append(f"* {method}: collisions per episode {_g(c_off)} without the shield, "
                         f"{_g(c_on)} with it; throughput {_g(t_off)} -> {_g(t_on)} veh/h.")
    return [*lines, "", *sentences, ""]


def load_reference(out_dir: Path) -> dict[tuple[str, str, bool], dict[str, float]]:
    """(controller, scenario, shield) -> metrics of the sanity reference under ``DIR``."""
    out = {}
    for path in sorted((out_dir / "reference" / "runs").glob("*/result.json")):
        result = read_json(path)
        spec = result["spec"]
        faked = {**result, "spec": {**spec, "total_env_steps": 1}}
        out[(spec["controller"], spec["scenario"], bool(spec["shield"]))] = run_metrics(faked)
    return out


def _reference(records: Sequence[RunRecord], reference: Mapping[tuple[str, str, bool],
               Mapping[str, float]], rng: np.random.Generator, n_boot: int) -> list[str]:
    if not reference:
        return []
    controllers = sorted({k[0] for k in reference})
    grouped = seed_values(records, by_scenario=True)
    head = []
    for m in REFERENCE_FIGURES:
        head += [METRICS[m].label, f"{controllers[0]}"]
    lines = [f"## Sanity reference: `{', '.join(controllers)}` on the same evaluation seeds",
             "", "The built-in controller drives the controlled vehicles, evaluated exactly as "
             "the learned policies' final evaluation (episodes, seeds, warm-up, shield setting); "
             "beside each learned figure (mean over seeds [95 % interval]) the controller's.",
             "", "| scenario | variant | " + " | ".join(head) + " |",
             "|" + "---|" * (len(head) + 2)]
    for scenario, method, shield in sorted(grouped, key=lambda k: (k[0], k[2], k[1])):
        ref = reference.get((controllers[0], scenario, shield))
        by_seed = grouped[(scenario, method, shield)]
        cells = []
        for m in REFERENCE_FIGURES:
            est = bootstrap_mean(np.array([v[m] for v in by_seed.values()]), rng, n_boot=n_boot)
            cells += [_cell(est), _g(ref[m]) if ref else "–"]
        lines.append(f"| {scenario} | {variant_label(method, shield)} | " + " | ".join(cells)
                     + " |")
    return [*lines, ""]


def _variant_table(title: str, intro: str, figures: Sequence[str],
                   records: Sequence[RunRecord], rng: np.random.Generator,
                   n_boot: int) -> list[str]:
    macro = macro_values(seed_values(records, by_scenario=True))
    lines = [f"## {title}", "", intro, "",
             "| variant | " + " | ".join(METRICS[m].label for m in figures) + " |",
             "|" + "---|" * (len(figures) + 1)]
    for method, shield in _variant_order(macro):
        by_seed = macro[(method, shield)]
        cells = [_cell(bootstrap_mean(np.array([v[m] for v in by_seed.values()]), rng,
                                      n_boot=n_boot)) for m in figures]
        lines.append(f"| {variant_label(method, shield)} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _scratch(records: Sequence[RunRecord], scratch: Sequence[RunRecord],
             rng: np.random.Generator, n_boot: int) -> list[str]:
    if not scratch:
        return []
    warm = macro_values(seed_values(records, by_scenario=True))
    cold = macro_values(seed_values(scratch, by_scenario=True))
    figures = ("return_final", "collisions_per_episode", "throughput_veh_per_h",
               "convergence_env_steps")
    lines = ["## What the warm start changes (from-scratch arm, `scratch/`)", "",
             "Warm-started minus from-scratch, paired by seed, macro over families "
             "[95 % interval].", "",
             "| variant | " + " | ".join(METRICS[m].label for m in figures) + " |",
             "|" + "---|" * (len(figures) + 1)]
    for key in _variant_order(cold):
        if key not in warm:
            continue
        seeds = sorted(set(warm[key]) & set(cold[key]))
        cells = [_cell(bootstrap_paired(np.array([warm[key][s][m] for s in seeds]),
                                        np.array([cold[key][s][m] for s in seeds]),
                                        np.subtract, rng, n_boot=n_boot)) for m in figures]
        lines.append(f"| {variant_label(*key)} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def write_readme(out_dir: Path, records: Sequence[RunRecord], results: Mapping[str, Any], *,
                 scratch: Sequence[RunRecord] = (), seed: int = 0, n_boot: int = 2000,
                 see_also: str | None = None) -> Path:
    """Write ``out_dir/README.md``; returns its path."""
    rng = np.random.default_rng([seed, 2])
    meta: dict[str, Any] = {}
    if (out_dir / "sweep.json").exists():
        meta = {k: v for k, v in read_json(out_dir / "sweep.json").items() if k != "runs"}
    any_spec = next(iter(results.values()))["spec"]
    revisions = sorted({str(r.get("git_revision")) for r in results.values()})
    cpu_s = sum(float(r.get("wall_s") or 0.0) for r in results.values())
    wall = ""
    if (out_dir / "summary.json").exists():
        last = float(read_json(out_dir / "summary.json")["wall_s"])
        wall = f"; the last invocation's wall time {last:.0f} s"
    claims = check_claims(records, rng, n_boot=n_boot)
    counts = verdict_counts(claims)
    lines = [f"# Comparison: profile `{meta.get('profile', '?')}`", "",
             f"Command: `{meta.get('command', '?')}`; {len(records)} finished runs, "
             f"{cpu_s / 3600:.2f} run-hours of training and evaluation{wall}; git revision(s): "
             f"{', '.join(revisions)}. Budget per run: {any_spec['total_env_steps']:,} env steps, "
             f"an evaluation every {any_spec['eval_every_steps']:,}, "
             f"{any_spec['eval_episodes']} episode(s) each; warm start: "
             f"{'`' + str(any_spec.get('init')) + '`' if any_spec.get('init') else 'none'}. "
             "Written by `rarl-safe report` from the stored results; definitions in "
             "docs/compare.md.", ""]
    if see_also is None and meta.get("profile") != "standard":
        see_also = ("This is not the `standard` profile: its budget and seeds are far too small "
                    "for conclusions about the methods. The comparison that answers the "
                    "question is the `standard` profile's, docs/results/standard "
                    "(docs/compare.md).")
    if see_also:
        lines += [see_also, ""]
    lines += _power(records)
    lines += ["## The seed's claims", "",
              "Effect of each RARL variant against the mean of the baselines (MAPPO-L, MACPO, "
              "Bi-AC, MAPPO) with the same shield setting, paired by seed; positive = the "
              "claimed direction. Verdict: **reproduced** when the whole 95 % interval lies at "
              "or beyond the claimed effect, **refuted** when it lies wholly short of it, "
              f"**inconclusive** otherwise and with fewer than {MIN_SEEDS} seeds (rule: "
              "`rarl_safe/experiments/claims.py`). "
              f"Rows: {counts['reproduced']} reproduced, {counts['refuted']} refuted, "
              f"{counts['inconclusive']} inconclusive.", "", *claims_markdown(claims), ""]
    lines += _shield_effects(records, rng, n_boot)
    lines += _reference(records, load_reference(out_dir), rng, n_boot)
    lines += _variant_table(
        "Scenario recognition (eq. 17)",
        "The learned context head's accuracy beside what always answering the most frequent "
        "context scores (majority-class rate) and the dedicated recogniser "
        "(`rarl_safe/risk/context.py`) on the same evaluation episodes; macro over families.",
        RECOGNITION, records, rng, n_boot)
    lines += _variant_table(
        "Learning stability and convergence",
        "Eq. 18 as the seed defines it (variance of the per-step rewards of the training "
        "episodes in the second half of training) beside the variance of the evaluation "
        "returns over the same half, and the env steps to 90 % of the way to the plateau.",
        STABILITY, records, rng, n_boot)
    lines += _scratch(records, scratch, rng, n_boot)
    path = out_dir / "README.md"
    write_text_atomic(path, "\n".join(lines))
    return path

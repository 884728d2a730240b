"""The report's figures (PNG), drawn only from stored results and the built tables.

* ``learning_curves.png``: evaluation return against env steps per scenario, mean over seeds
  with a 95 % bootstrap band over seeds (one seed: the band is +-1 std over that run's
  evaluation episodes, and the title says so).
* ``frontier.png``: collisions per episode against throughput per variant (Table 3, with
  intervals), the non-dominated variants joined: the safety-efficiency frontier.
* ``per_scenario.png``: collisions per episode and throughput per scenario (Table 4).
* ``recognition.png``: scenario-recognition accuracy per scenario (Table 4).
* ``lambda.png``: Lagrange multiplier against env steps for runs that log one (train_log's
  ``lambda``), mean over seeds.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.experiments._io import write_atomic
from rarl_safe.experiments.profiles import METHODS
from rarl_safe.experiments.stats import bootstrap_mean
from rarl_safe.experiments.tables import RunRecord, Table, variant_label


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _colour(method: str) -> Any:
    import matplotlib

    rank = METHODS.index(method) if method in METHODS else len(METHODS)
    return matplotlib.colormaps["tab10"](rank % 10)


def _save(fig: Any, path: Path) -> None:
    def writer(tmp: Path) -> None:
        fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight")

    write_atomic(path, writer)
    _plt().close(fig)


def _variants(records: Sequence[RunRecord]) -> list[tuple[str, bool]]:
    rank = {m: i for i, m in enumerate(METHODS)}
    variants = {(r.method, r.shield) for r in records}
    return sorted(variants, key=lambda v: (rank.get(v[0], 99), not v[1]))


def _select(records: Sequence[RunRecord], scen: str, method: str, shield: bool) -> list[RunRecord]:
    return [r for r in records if (r.scenario, r.method, r.shield) == (scen, method, shield)]


def _curve(
    runs: Sequence[RunRecord], results: Mapping[str, Mapping[str, Any]], key: str, field: str,
    rng: np.random.Generator, n_boot: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """x, mean, low, high over seeds of ``results[run][key][*][field]`` (a seed's runs averaged)."""
    by_seed: dict[int, dict[int, list[float]]] = {}
    spread: dict[int, list[float]] = {}
    for r in runs:
        for row in results[r.run_id].get(key) or []:
            value = row.get(field)
            if value is None:
                continue
            steps = int(row["env_steps"])
            by_seed.setdefault(r.seed, {}).setdefault(steps, []).append(float(value))
            if "return_std" in row:
                spread.setdefault(steps, []).append(float(row["return_std"]))
    xs = sorted({s for per in by_seed.values() for s in per})
    mean, low, high = [], [], []
    for s in xs:
        vals = np.array([np.mean(per[s]) for per in by_seed.values() if s in per])
        est = bootstrap_mean(vals, rng, n_boot=n_boot)
        mean.append(est.value)
        if math.isfinite(est.low) or not spread.get(s):
            low.append(est.low)
            high.append(est.high)
        else:
            sd = float(np.mean(spread[s]))
            low.append(est.value - sd)
            high.append(est.value + sd)
    return np.array(xs), np.array(mean), np.array(low), np.array(high), len(by_seed)


def _by_scenario_axes(plt: Any, scenarios: Sequence[str], ylabel: str) -> tuple[Any, list[Any]]:
    fig, axes = plt.subplots(1, len(scenarios), figsize=(5.2 * len(scenarios), 4.0), squeeze=False)
    for ax, scen in zip(axes[0], scenarios, strict=True):
        ax.set_title(scen)
        ax.set_xlabel("env steps")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    return fig, list(axes[0])


def learning_curves(
    records: Sequence[RunRecord], results: Mapping[str, Mapping[str, Any]], path: Path,
    rng: np.random.Generator, n_boot: int,
) -> None:
    """Evaluation return against env steps, one panel per scenario."""
    plt = _plt()
    scenarios = sorted({r.scenario for r in records})
    fig, axes = _by_scenario_axes(plt, scenarios, "evaluation return")
    n_seeds = 0
    for ax, scen in zip(axes, scenarios, strict=True):
        for method, shield in _variants(records):
            runs = _select(records, scen, method, shield)
            if not runs:
                continue
            x, y, lo, hi, n_seeds = _curve(runs, results, "evaluations", "return_mean", rng, n_boot)
            style = "-" if shield else "--"
            ax.plot(x, y, style, color=_colour(method), label=variant_label(method, shield))
            ax.fill_between(x, lo, hi, color=_colour(method), alpha=0.12, linewidth=0)
    band = "95 % bootstrap band over seeds" if n_seeds > 1 else "band: +-1 std over eval episodes"
    fig.suptitle(f"Learning curves ({band})")
    axes[-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    _save(fig, path)


def lambda_trajectories(
    records: Sequence[RunRecord], results: Mapping[str, Mapping[str, Any]], path: Path,
    rng: np.random.Generator, n_boot: int,
) -> bool:
    """Lagrange multipliers against env steps; False (no file) when no run logs one."""
    with_lambda = [
        r for r in records
        if any(row.get("lambda") is not None for row in results[r.run_id].get("train_log") or [])
    ]
    if not with_lambda:
        return False
    plt = _plt()
    scenarios = sorted({r.scenario for r in with_lambda})
    fig, axes = _by_scenario_axes(plt, scenarios, "lambda")
    for ax, scen in zip(axes, scenarios, strict=True):
        for method, shield in _variants(with_lambda):
            runs = _select(with_lambda, scen, method, shield)
            if not runs:
                continue
            x, y, lo, hi, _ = _curve(runs, results, "train_log", "lambda", rng, n_boot)
            ax.plot(x, y, "-" if shield else "--", color=_colour(method),
                    label=variant_label(method, shield))
            ax.fill_between(x, lo, hi, color=_colour(method), alpha=0.12, linewidth=0)
    fig.suptitle("Lagrange multiplier (train_log lambda), mean over seeds")
    axes[-1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    _save(fig, path)
    return True


def _rows(table: Table) -> list[tuple[tuple[Any, ...], dict[str, Any]]]:
    return [(keys, est) for keys, _n, est in table.rows]


def frontier(overall: Table, path: Path) -> None:
    """Collisions per episode against throughput per variant, non-dominated ones joined."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 5.0))
    points = []
    for (method, shield), est in _rows(overall):
        x, y = est["throughput_veh_per_h"], est["collisions_per_episode"]
        if not (math.isfinite(x.value) and math.isfinite(y.value)):
            continue
        xerr = None if not math.isfinite(x.low) else [[x.value - x.low], [x.high - x.value]]
        yerr = None if not math.isfinite(y.low) else [[y.value - y.low], [y.high - y.value]]
        on = shield == "on"
        ax.errorbar(x.value, y.value, xerr=xerr, yerr=yerr, fmt="o" if on else "s",
                    color=_colour(method), mfc=_colour(method) if on else "white", capsize=3,
                    label=variant_label(method, on))
        points.append((x.value, y.value))
    # Non-dominated: no other point has at least the throughput and at most the collisions.
    front = sorted(
        p for p in points
        if not any(q != p and q[0] >= p[0] and q[1] <= p[1] for q in points)
    )
    if len(front) > 1:
        ax.plot(*zip(*front, strict=True), ":", color="grey", label="non-dominated")
    ax.set_xlabel("throughput [veh/h]")
    ax.set_ylabel("collisions / evaluation episode")
    ax.set_title("Safety-efficiency frontier (Table 3, 95 % CI over seeds)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    _save(fig, path)


def _grouped_bars(ax: Any, per_scenario: Table, figure: str, ylabel: str) -> None:
    rows = _rows(per_scenario)
    scenarios = sorted({k[0] for k, _ in rows})
    variants: list[tuple[str, str]] = []
    for k, _ in rows:
        if (k[1], k[2]) not in variants:
            variants.append((k[1], k[2]))
    width = 0.8 / max(1, len(variants))
    for j, (method, shield) in enumerate(variants):
        xs, ys, errs = [], [], []
        for i, scen in enumerate(scenarios):
            est = next((e for k, e in rows if k == (scen, method, shield)), None)
            if est is None:
                continue
            e = est[figure]
            xs.append(i - 0.4 + width * (j + 0.5))
            ys.append(e.value)
            errs.append([e.value - e.low, e.high - e.value] if math.isfinite(e.low) else [0, 0])
        on = shield == "on"
        has_ci = bool(errs) and bool(np.any(np.array(errs) != 0))  # no caps without intervals
        ax.bar(xs, ys, width, yerr=np.array(errs).T if has_ci else None, capsize=2,
               color=_colour(method), alpha=1.0 if on else 0.45, hatch="" if on else "//",
               edgecolor="black", linewidth=0.3, label=variant_label(method, on))
        for x, y in zip(xs, ys, strict=True):
            if y == 0.0:  # a measured zero, not a missing bar: a coloured base and a "0"
                ax.plot([x - width / 2, x + width / 2], [0, 0], color=_colour(method), lw=3,
                        solid_capstyle="butt", zorder=3, clip_on=False)
                ax.annotate("0", (x, 0), xytext=(0, 2), textcoords="offset points",
                            ha="center", va="bottom", fontsize=7)
    ax.set_xticks(range(len(scenarios)), scenarios)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, axis="y")


def per_scenario_bars(per_scenario: Table, path: Path) -> None:
    """Collisions per episode and throughput per scenario and variant."""
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(10, 7.5))
    _grouped_bars(axes[0], per_scenario, "collisions_per_episode", "collisions / episode")
    _grouped_bars(axes[1], per_scenario, "throughput_veh_per_h", "throughput [veh/h]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=7, ncol=6, loc="lower center", frameon=False)
    fig.suptitle("Per scenario (Table 4, 95 % CI over seeds; hatched: without shield; "
                 "0: measured zero)")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    _save(fig, path)


def recognition(per_scenario: Table, path: Path) -> None:
    """Scenario-recognition accuracy per scenario and variant."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(10, 4.2))
    _grouped_bars(ax, per_scenario, "context_accuracy", "recognition accuracy")
    ax.set_ylim(0.0, 1.05)
    ax.legend(fontsize=7, ncol=4, loc="best")
    ax.set_title("Scenario-recognition accuracy of the auxiliary context head (eq. 17)")
    _save(fig, path)

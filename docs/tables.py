"""Measured figures in docs/ rendered from their committed result files, so they cannot go stale.

In a Markdown file of docs/, a table rendered here sits between two comment lines::

    <!-- table: replay-shared-data -->
    | recording | vehicles | ... |
    <!-- /table -->

and a single figure in the prose between two inline comments, naming its source file (relative
to the repository root), the key path into the JSON (dots; list indices are numbers; ``%20``
for a space inside a key) and a
format (a Python format spec, or ``n`` for an integer with spaces between thousands; ``*1e3`` or
``/60`` after it scales, e.g. seconds to milliseconds or minutes)::

    <!-- value: docs/results/replay/lanker.json context.accuracy .2f -->0.91<!-- /value -->

A source ``derived:NAME`` is a figure computed from result files (a range over rows, say) by
the function registered as NAME in :data:`DERIVED`.

``python docs/tables.py`` rewrites every block and value from its source; ``python
docs/tables.py --check`` changes nothing and exits 1 naming each block that differs from what its
source gives (tests/test_docs_tables.py runs it). A table is added by writing a renderer below
and registering it in :data:`TABLES` with the JSON files it reads.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

# The renderers live beside this file (also when a test loads it by its path).
sys.path.insert(0, str(Path(__file__).resolve().parent))
from tables_bench import (
    DERIVED,
    env_step,
    env_step_medium,
    env_step_medium_c896ccc,
    junction_collisions,
    parallel_workers,
    risk_update,
    risk_update_loaded,
    shield_controllers,
    shield_highway_env,
    train_throughput,
    train_throughput_ab,
    train_throughput_ab_passes,
)
from tables_common import _table, fmt, load, lookup

ROOT = Path(__file__).resolve().parents[1]
REPLAY_RESULTS = "docs/results/replay"
#: The replayed recordings of docs/replay.md: result file name -> row label.
REPLAYED = {
    "us101": "US-101 (CommonRoad, highway)",
    "peach_xml": "Peachtree (CommonRoad, intersection)",
    "lanker": "Lankershim (CommonRoad, intersection)",
    "peach_csv": "Peachtree NGSIM CSV (5 000 rows, 2 segments)",
    "interaction": "INTERACTION fixture (synthetic)",
}
BLOCK = re.compile(r"^<!-- table: (?P<name>[\w-]+) -->\n(?P<body>.*?)^<!-- /table -->$",
                   re.MULTILINE | re.DOTALL)
VALUE = re.compile(r"<!-- value: (?P<source>\S+) (?P<key>\S+) (?P<spec>\S+) -->(?P<text>.*?)"
                   r"<!-- /value -->", re.DOTALL)


def _rate(x: float) -> str:
    return "0" if x == 0 else f"{x:.3f}"


def replay_shared_data(root: Path) -> str:
    """docs/replay.md: one row per replayed recording of the shared data."""
    rows = []
    for name, label in REPLAYED.items():
        d = load(root, f"{REPLAY_RESULTS}/{name}.json")
        ctx = d["context"]
        size = d["intervention_size_mps2"]["median"] if d["interventions"] else None
        rows.append([
            label, fmt(d["vehicles"], "n"), fmt(d["vehicle_steps"], "n"),
            f"{d['risk_mean']:.4f}", f"{d['risk_quantiles']['q99']:.3f}",
            f"{d['interventions']} ({_rate(d['intervention_rate'])})", fmt(size, ".2f"),
            f"{d['barrier_violations']} / {d['vehicle_steps_with_relations']} "
            f"({d['barrier_violation_vehicles']})",
            f"{d['recorded_lane_changes']} / {d['lane_changes_refused']}",
            f"{ctx['accuracy']:.3f} ({ctx['majority_class_share']:.3f})"])
    return _table(["recording", "vehicles", "vehicle-steps", "risk mean", "risk q99",
                   "interventions", "median size [m/s²]", "barrier violations", "lane changes",
                   "context"], rows)


def replay_risk_levels(root: Path) -> str:
    """docs/replay.md: interventions per risk level (levels with vehicle-steps only)."""
    rows = []
    for name, label in REPLAYED.items():
        d = load(root, f"{REPLAY_RESULTS}/{name}.json")
        for level in d["interventions_by_risk_level"]:
            if level["samples"]:
                rows.append([label.split(" (")[0] if "CSV" not in label else "Peachtree CSV",
                             f"{level['risk_from']:g}-{level['risk_to']:g}",
                             fmt(level["samples"], "n"), fmt(level["interventions"], "n"),
                             _rate(level["interventions"] / level["samples"])])
    return _table(["recording", "risk level", "vehicle-steps", "interventions", "rate"], rows)


def replay_context(root: Path) -> str:
    """docs/replay.md: the recogniser's recall per derived context (support in brackets)."""
    classes: list[str] = []
    data = {name: load(root, f"{REPLAY_RESULTS}/{name}.json")["context"] for name in REPLAYED}
    for ctx in data.values():
        classes += [c for c in ctx["support"] if c not in classes]
    rows = []
    for name, label in REPLAYED.items():
        ctx = data[name]
        rows.append([label, f"{ctx['accuracy']:.3f}"] + [
            f"{ctx['recall'][c]:.3f} ({fmt(ctx['support'][c], 'n')})" if c in ctx["support"]
            else "" for c in classes])
    return _table(["recording", "accuracy", *(c.replace("_", " ") for c in classes)], rows)


def shield_latency(root: Path) -> str:
    """docs/shield.md: benchmarks/shield_latency.py's last run."""
    d = load(root, "benchmarks/results/shield_latency.json")
    rows = [[str(r["n_vehicles"]), f"{r['filter_default_s'] * 1e6:,.0f}",
             f"{r['filter_qp_osqp_s'] * 1e6:,.0f}", f"{r['bare_osqp_update_solve_s'] * 1e6:,.0f}",
             f"{r['ratio_filter_qp_osqp_over_bare_osqp']:.2f}",
             f"{r['ratio_cvxpy_solve_over_filter_qp_osqp']:.2f}",
             f"{100 * r['speedup_share_of_controlled']:.1f} %"] for r in d["rows"]]
    return _table(["N", "filter, default (closed form) [us]", "filter, QP path, OSQP [us]",
                   "bare OSQP update+solve [us]", "ratio QP path / bare",
                   "cvxpy solve / QP path", "share sped up (allow_speedup)"], rows).replace(
        "| --- | --- | --- | --- | --- | --- | --- |", "|---|---|---|---|---|---|---|")


def shield_mpc_latency(root: Path) -> str:
    """docs/shield_mpc.md: filter latency of the one-step shield and the MPC."""
    d = load(root, "benchmarks/results/shield_mpc.json")["latency"]
    rows = [[key.removeprefix("N="), f"{v['one_step']['median_ms']:.2f} ms",
             f"{v['mpc']['median_ms']:.1f} ms", f"{v['mpc']['p95_ms']:.1f} ms",
             f"{v['ratio_median']:.0f}x"] for key, v in d.items()]
    return _table(["N", "one-step median", "MPC median", "MPC p95", "ratio"], rows)


def shield_mpc_closed_loop(root: Path) -> str:
    """docs/shield_mpc.md: the platoon closed loop of the one-step shield and both MPCs."""
    d = load(root, "benchmarks/results/shield_mpc.json")["closed_loop"]
    runs = [d["one_step"], d["mpc"], d["mpc_decay"]]

    def fallbacks(run: dict[str, Any]) -> int:
        return sum(n for seed in run["per_seed"] for status, n in seed["status"].items()
                   if "fallback" in status)

    metrics = [
        ("mean intervention \\|a - proposal\\|",
         lambda r: f"{r['mean_intervention_mps2']:.4f} m/s²"),
        ("mean follower speed", lambda r: f"{r['mean_speed_mps']:.3f} m/s"),
        ("distance covered by the last follower (mean)",
         lambda r: f"{r['last_follower_distance_m']:.1f} m"),
        ("flow 3600 v / spacing", lambda r: f"{r['flow_veh_per_h']:.0f} veh/h"),
        ("smallest gap", lambda r: f"{r['min_gap_m']:.2f} m"),
        ("collisions / fallbacks", lambda r: f"{r['collisions']} / {fallbacks(r)}"),
    ]
    rows = [[name, *(show(r) for r in runs)] for name, show in metrics]
    return _table(["metric", "one-step", "MPC", "MPC, decay"], rows)


def shield_sumo_closed_loop(root: Path) -> str:
    """docs/shield_sumo.md: benchmarks/shield_sumo_closed_loop.py, shielded and not."""
    d = load(root, "benchmarks/results/shield_sumo_closed_loop.json")
    rows = [[f"`{r['scenario']}`", "yes" if r["shielded"] else "no", str(r["at_fault"]),
             str(r["collisions"]), str(r["controlled_involved"]),
             str(r["sumo_collider_controlled"]), str(r["controlled_steps"]),
             f"{100 * r['accel_interventions'] / r['controlled_steps']:.0f} %",
             f"{r['lane_changes_refused']}/{r['lane_changes_proposed']}",
             f"{r['throughput_vph']:.0f}"] for r in d["runs"]]
    return _table(["scenario", "shield", "at fault", "collisions", "with AV", "AV collider",
                   "AV steps", "interventions", "lane changes refused", "throughput (veh/h)"],
                  rows).replace("| --- " * 10 + "|", "|---" * 10 + "|")


#: Rendered tables: name -> renderer (repository root -> Markdown table).
TABLES: dict[str, Callable[[Path], str]] = {
    "replay-shared-data": replay_shared_data,
    "replay-risk-levels": replay_risk_levels,
    "replay-context": replay_context,
    "shield-latency": shield_latency,
    "shield-mpc-latency": shield_mpc_latency,
    "shield-mpc-closed-loop": shield_mpc_closed_loop,
    "shield-sumo-closed-loop": shield_sumo_closed_loop,
    "shield-controllers": shield_controllers,
    "shield-highway-env": shield_highway_env,
    "risk-update": risk_update,
    "risk-update-loaded": risk_update_loaded,
    "env-step": env_step,
    "junction-collisions": junction_collisions,
    "train-throughput-ab": train_throughput_ab,
    "train-throughput-ab-passes": train_throughput_ab_passes,
    "env-step-medium": env_step_medium,
    "env-step-medium-c896ccc": env_step_medium_c896ccc,
    "train-throughput": train_throughput,
    "parallel-workers": parallel_workers,
}


def render(text: str, root: Path, where: str = "") -> tuple[str, list[str]]:
    """``text`` with every block and value rendered, and the ones that changed."""
    changed: list[str] = []

    def table(m: re.Match[str]) -> str:
        name = m["name"]
        if name not in TABLES:
            raise KeyError(f"{where}: table {name!r} has no renderer in docs/tables.py")
        body = TABLES[name](root)
        if body != m["body"]:
            changed.append(f"{where}: table {name}")
        return f"<!-- table: {name} -->\n{body}<!-- /table -->"

    def value(m: re.Match[str]) -> str:
        source = m["source"]
        if source.startswith("derived:"):
            data = DERIVED[source.removeprefix("derived:")](root)
        else:
            data = load(root, source)
        got = fmt(lookup(data, m["key"]), m["spec"])
        if got != m["text"]:
            changed.append(f"{where}: value {m['key']} of {m['source']} is {got!r}, the text "
                           f"says {m['text']!r}")
        return f"<!-- value: {m['source']} {m['key']} {m['spec']} -->{got}<!-- /value -->"

    return VALUE.sub(value, BLOCK.sub(table, text)), changed


def run(root: Path, check: bool) -> list[str]:
    """Render every Markdown file of ``root``/docs; returns what differs (and, unless
    ``check``, writes the rendered files)."""
    stale: list[str] = []
    for path in sorted((root / "docs").rglob("*.md")):
        text = path.read_text(encoding="utf-8")
        new, changed = render(text, root, str(path.relative_to(root)))
        stale += changed
        if changed and not check:
            path.write_text(new, encoding="utf-8")
    return stale


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="change nothing; exit 1 if a table or value differs from its source")
    args = parser.parse_args(argv)
    stale = run(ROOT, args.check)
    for line in stale:
        print(("stale: " if args.check else "rendered: ") + line)
    return 1 if stale and args.check else 0


if __name__ == "__main__":
    sys.exit(main())

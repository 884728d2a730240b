"""What ``rarl-safe shield`` writes and prints: summary.json, CSV files, the summary table.

DIR gets (all written atomically: a temporary file, then ``os.replace``):

* ``summary.json``: the shielded run's metrics at the top level (``collisions_total``,
  ``collisions_at_fault``, ``throughput_veh_per_h``, ``intervention_rate``, ``fallback_steps``,
  ``steps`` and the others of :mod:`rarl_safe.shielded_sumo.run.runner`), the same under
  ``"unshielded"`` when that run was made, and ``"collisions"`` (the at-fault verdicts);
* ``summary.csv``: one row per run (``run`` = shielded / unshielded) with the scalar metrics;
* ``steps.csv`` (and ``steps_unshielded.csv``): one row per step
  (:data:`rarl_safe.shielded_sumo.run.runner.STEP_COLUMNS`).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

from rarl_safe._io import write_text_atomic
from rarl_safe.shielded_sumo.run.runner import STEP_COLUMNS

SCALARS: tuple[str, ...] = (
    "steps", "simulated_s", "controlled_vehicle_steps", "collisions_total",
    "collisions_controlled_involved", "collisions_at_fault", "collisions_background",
    "throughput_veh_per_h", "mean_speed_mps", "travel_time_s", "controlled_arrived",
    "intervention_rate", "accel_intervention_rate", "mean_intervention_mps2",
    "lane_changes_proposed", "lane_changes_refused", "fallback_steps", "deadlock_s",
    "vehicles_stuck_60s", "wall_s",
)


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (:func:`rarl_safe._io.write_text_atomic`)."""
    write_text_atomic(path, text)


def clean(value: Any) -> Any:
    """NaN and infinities become null (JSON has neither)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    return value


def public(result: dict[str, Any]) -> dict[str, Any]:
    """A run's result without the per-step rows, the verdict list and the recording."""
    return {k: v for k, v in result.items()
            if k not in ("step_rows", "at_fault_events", "recording")}


def summary(shielded: dict[str, Any], unshielded: dict[str, Any] | None) -> dict[str, Any]:
    """The summary.json document."""
    out = public(shielded)
    out["collisions"] = shielded["at_fault_events"]
    if unshielded is not None:
        un = public(unshielded)
        un["collisions"] = unshielded["at_fault_events"]
        out["unshielded"] = un
    return clean(out)


def _csv(header: tuple[str, ...], rows: list[list[Any]]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buf.getvalue()


def write_outputs(out_dir: Path, shielded: dict[str, Any],
                  unshielded: dict[str, Any] | None) -> list[Path]:
    """Write every file of DIR; returns their paths."""
    written = []
    doc = summary(shielded, unshielded)
    path = out_dir / "summary.json"
    write_atomic(path, json.dumps(doc, indent=2) + "\n")
    written.append(path)
    runs = [("shielded", shielded)] + ([("unshielded", unshielded)] if unshielded else [])
    rows = [[name, *(clean(res.get(k)) for k in SCALARS)] for name, res in runs]
    path = out_dir / "summary.csv"
    write_atomic(path, _csv(("run", *SCALARS), rows))
    written.append(path)
    for name, res in runs:
        path = out_dir / ("steps.csv" if name == "shielded" else f"steps_{name}.csv")
        write_atomic(path, _csv(STEP_COLUMNS, res["step_rows"]))
        written.append(path)
    return written


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 10 else f"{value:.1f}"
    return str(value)


TABLE_ROWS: tuple[tuple[str, str], ...] = (
    ("collisions (all)", "collisions_total"),
    ("  with a controlled vehicle", "collisions_controlled_involved"),
    ("  controlled vehicle at fault", "collisions_at_fault"),
    ("throughput [veh/h]", "throughput_veh_per_h"),
    ("mean speed, controlled [m/s]", "mean_speed_mps"),
    ("travel time, controlled [s]", "travel_time_s"),
    ("intervention rate", "intervention_rate"),
    ("mean intervention [m/s^2]", "mean_intervention_mps2"),
    ("lane changes refused / proposed", ""),
    ("fallback vehicle-steps", "fallback_steps"),
    ("deadlock [s]", "deadlock_s"),
    ("vehicles stuck 60 s (most at once)", "vehicles_stuck_60s"),
    ("shield latency p50 / p99 [ms]", ""),
)


def table(shielded: dict[str, Any], unshielded: dict[str, Any] | None) -> str:
    """The summary table printed at the end."""
    runs = [shielded] + ([unshielded] if unshielded else [])
    head = ["", "shielded"] + (["unshielded"] if unshielded else [])
    lines = [f"{head[0]:<34}" + "".join(f"{h:>14}" for h in head[1:])]
    for label, key in TABLE_ROWS:
        cells = []
        for res in runs:
            if label.startswith("lane changes"):
                cells.append(f"{res['lane_changes_refused']}/{res['lane_changes_proposed']}")
            elif label.startswith("shield latency"):
                lat = res["shield_latency_ms"]
                cells.append("-" if lat["p50"] is None else f"{lat['p50']:.2f}/{lat['p99']:.2f}")
            else:
                cells.append(_fmt(res.get(key)))
        lines.append(f"{label:<34}" + "".join(f"{c:>14}" for c in cells))
    return "\n".join(lines)

"""One call from a recording file to the report folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.replay.analysis import replay
from rarl_safe.replay.config import ReplayConfig
from rarl_safe.replay.recording import save_replay_recording
from rarl_safe.replay.report import write_report
from rarl_safe.replay.summary import summarise
from scenarios.replay import load_recording


def run_replay(path: Path | str, out: Path | str, map_path: Path | str | None = None,
               cfg: ReplayConfig | None = None, record: bool = False,
               units: dict[str, str] | None = None) -> dict[str, Any]:
    """Load ``path`` (format detected; ``map_path``: an INTERACTION track file's Lanelet2
    map; ``units``: quantity -> unit where the file's differ from its format's), replay it and
    write replay.json, report.md and the plots into ``out``; returns the content of
    replay.json. ``record``: also write ``out/recording.npz``
    (:mod:`rarl_safe.replay.recording`) for ``rarl-safe render``."""
    from rarl_safe._progress import StepProgress

    cfg = cfg or ReplayConfig()
    table, lane_map, fmt = load_recording(path, map_path, units)
    seg = table.segments
    steps = len(np.unique(seg * (int(table.step.max()) + 2) + table.step)) if table.n_rows else 0
    with StepProgress(steps, "replay", "step") as bar:
        samples, scenes, extra = replay(table, lane_map, cfg, bar.update)
    summary = summarise(table, samples, cfg, fmt, extra)
    if map_path is not None:
        summary["map"] = str(map_path)
    write_report(Path(out), summary, samples, scenes, lane_map, cfg, table.dt_s)
    if record:
        meta = {"file": Path(path).name, "format": fmt, "seed": cfg.seed,
                "risk_statistic": cfg.risk_statistic}
        save_replay_recording(Path(out) / "recording.npz", samples, scenes, lane_map,
                              table.dt_s, meta)
    return summary

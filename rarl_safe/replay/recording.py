"""A replay as a :class:`rarl_safe.recording.Recording` (``rarl-safe replay --record``).

One frame per recorded scene; every vehicle is a human (``controlled`` False) whose risk is
the statistic the shield took and whose ``intervened`` / ``fallback`` / refused lane change
flags say what the shield would have done had that driver been shielded
(:mod:`rarl_safe.replay.analysis`). There is no SUMO network: the lane map's lanelet bounds,
where the format has one, are stored as lane outlines.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.recording import Recorder, Recording
from rarl_safe.replay.analysis import Samples
from rarl_safe.shield import Reason
from scenarios.replay import LaneMap, ReplayScene


def replay_recording(samples: Samples, scenes: list[ReplayScene], lane_map: LaneMap | None,
                     dt_s: float, meta: dict[str, Any]) -> Recording:
    """The frames of ``scenes`` with the samples of :func:`~rarl_safe.replay.replay` (which
    are in scene order, vehicle by vehicle)."""
    lanes = []
    if lane_map is not None:
        for ll in lane_map.lanelets:
            lanes.extend([ll.left_m, ll.right_m])
    rec = Recorder({"source": "replay", "lane_outline": "lanelet bounds, left then right",
                    **meta}, dt_s=dt_s, lanes=lanes)
    risk = np.asarray(samples.risk, dtype=float)
    intervened = np.asarray(samples.intervened, dtype=bool)
    fallback = np.asarray(samples.reason, dtype=np.int64) == int(Reason.FALLBACK)
    lane_change = np.asarray(samples.lane_change, dtype=np.int64)
    refused = np.asarray(samples.lane_change_refused, dtype=bool)
    at = 0
    for scene in scenes:
        n = len(scene.ids)
        if samples.vehicle[at:at + n] != list(scene.ids):
            raise ValueError(f"samples out of step with the scenes at step {scene.step}")
        part = slice(at, at + n)
        rec.frame(scene.step * dt_s, scene.ids, scene.centre_m, scene.heading_rad,
                  scene.length_m, scene.width_m, scene.speed_mps, risk=risk[part],
                  intervened=intervened[part], fallback=fallback[part],
                  lane_change=lane_change[part], lane_change_refused=refused[part])
        at += n
    return rec.recording()


def save_replay_recording(path: Path, samples: Samples, scenes: list[ReplayScene],
                          lane_map: LaneMap | None, dt_s: float,
                          meta: dict[str, Any]) -> Path:
    return replay_recording(samples, scenes, lane_map, dt_s, meta).save(path)

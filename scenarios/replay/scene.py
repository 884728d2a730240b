"""Per-step scenes of a recording, in the array form the risk features read.

A vehicle's leader is the closest other vehicle ahead of it in its own heading frame, within
``lateral_tolerance_m`` sideways and heading within ``max_heading_diff_rad`` (crossing traffic
is not a leader); the gap is bumper to bumper along the follower's heading. Positions are
reported at the front bumper. Every recorded vehicle is a human (``controlled`` False).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from scenarios.replay.table import Trajectories

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ReplayScene:
    """One recorded step; satisfies ``rarl_safe.risk.RiskScene``."""

    step: int
    ids: list[str]
    speed_mps: FloatArray
    accel_mps2: FloatArray
    lane_index: NDArray[np.int64]
    xy_m: FloatArray
    """(N, 2) front bumper."""
    controlled: NDArray[np.bool_]
    pairs: NDArray[np.int64]
    """(M, 2) [follower, leader]."""
    gap_m: FloatArray


def leaders(xy_m: FloatArray, heading_rad: FloatArray, length_m: FloatArray,
            width_m: FloatArray, lateral_tolerance_m: float = 0.5,
            max_heading_diff_rad: float = np.pi / 4) -> tuple[NDArray[np.int64], FloatArray]:
    """(M, 2) [follower, leader] and (M,) gaps [m] from centre positions, at most one leader
    per vehicle."""
    n = xy_m.shape[0]
    if n < 2:
        return np.zeros((0, 2), dtype=np.int64), np.zeros(0)
    fwd = np.stack([np.cos(heading_rad), np.sin(heading_rad)], axis=1)
    delta = xy_m[None, :, :] - xy_m[:, None, :]  # [i, j]: i to j
    along = (delta * fwd[:, None, :]).sum(axis=2)
    side = np.abs(delta[..., 0] * fwd[:, None, 1] - delta[..., 1] * fwd[:, None, 0])
    turn = np.abs((heading_rad[None, :] - heading_rad[:, None] + np.pi) % (2 * np.pi) - np.pi)
    gap = along - 0.5 * (length_m[:, None] + length_m[None, :])
    ok = ((along > 0.0) & (side < 0.5 * (width_m[:, None] + width_m[None, :])
                           + lateral_tolerance_m) & (turn < max_heading_diff_rad))
    np.fill_diagonal(ok, False)
    cand = np.where(ok, along, np.inf)
    best = np.argmin(cand, axis=1)
    has = np.isfinite(cand[np.arange(n), best])
    follower = np.flatnonzero(has)
    pairs = np.stack([follower, best[has]], axis=1).astype(np.int64)
    return pairs, np.maximum(gap[follower, best[has]], 0.0)


def replay_scenes(t: Trajectories) -> Iterator[ReplayScene]:
    """The scenes of every recorded step, in time order."""
    lanes = sorted(set(t.lane))
    lane_number = {name: i for i, name in enumerate(lanes)}
    for step in t.steps():
        rows = t.rows_at(int(step))
        heading = t.heading_rad[rows]
        centre = np.stack([t.x_m[rows], t.y_m[rows]], axis=1)
        half = 0.5 * t.length_m[rows]
        front = centre + half[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=1)
        pairs, gap = leaders(centre, heading, t.length_m[rows], t.width_m[rows])
        yield ReplayScene(
            step=int(step), ids=[t.vehicle_id[r] for r in rows], speed_mps=t.speed_mps[rows],
            accel_mps2=t.accel_mps2[rows],
            lane_index=np.array([lane_number[t.lane[r]] for r in rows], dtype=np.int64),
            xy_m=front, controlled=np.zeros(rows.size, dtype=bool), pairs=pairs, gap_m=gap)

"""The numpy implementation of ``conflict.yield_obstacles`` before its compiled kernel
(``rarl_safe/shield/_conflict_kernel.py``), kept as the reference the kernel must equal
(tests/shield/test_conflict_kernel.py)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.conflict import (
    FIRST_COME,
    ConflictRelations,
    _time_to_cover,
    release_cycles,
)

FloatArray = NDArray[np.float64]


def yield_obstacles(
    conflicts: ConflictRelations,
    speed_mps: FloatArray,
    controlled: NDArray[np.bool_],
    risk: FloatArray,
    cfg: ShieldConfig,
) -> tuple[NDArray[np.bool_], NDArray[np.int64], FloatArray]:
    """(C, 2) which controlled vehicle of each relation must stop before the zone, and the
    obstacle rows ``(vehicle, -1)`` with their gaps to append to the scene."""
    if conflicts.size == 0:
        return np.zeros((0, 2), bool), np.zeros((0, 2), np.int64), np.zeros(0)
    v = speed_mps[conflicts.pairs]  # (C, 2)
    entry, exit_ = conflicts.entry_m, conflicts.exit_m
    # discrete braking travels up to B dt^2/8 further than v^2/(2B) (found by rarl-safe verify)
    stop_m = v * v / (2.0 * cfg.brake_mps2) + cfg.brake_mps2 * cfg.dt_s**2 / 8.0
    committed = (entry <= 0.0) | (entry < stop_m)
    reach = _time_to_cover(entry, v, cfg.conflict_other_accel_mps2)  # earliest arrival
    clear = _time_to_cover(exit_, v, 0.0)  # at the current speed
    margin = cfg.risk.conflict_margin(risk[conflicts.pairs])
    ctrl = controlled[conflicts.pairs]
    prio = conflicts.priority.copy()
    fcfs = prio == FIRST_COME
    first_a = (reach[:, 0] < reach[:, 1]) | (
        (reach[:, 0] == reach[:, 1]) & (conflicts.pairs[:, 0] < conflicts.pairs[:, 1]))
    prio[fcfs] = np.where(first_a[fcfs], 0, 1)
    clears_first = np.stack(
        [clear[:, 0] + margin[:, 0] <= reach[:, 1], clear[:, 1] + margin[:, 1] <= reach[:, 0]], 1
    )
    goes = np.zeros_like(committed)
    for side in (0, 1):
        other = 1 - side
        goes[:, side] = (
            committed[:, side] | clears_first[:, side] | ((prio == side) & ~committed[:, other])
        )
    # Never both within the margin: the vehicle without priority yields unless it is
    # committed, and then the one with priority yields (unless it is committed too).
    clash = goes[:, 0] & goes[:, 1] & ~clears_first[:, 0] & ~clears_first[:, 1]
    for side in (0, 1):
        without = clash & (prio != side) & ~committed[:, side]
        goes[without, side] = False
    clash &= goes[:, 0] & goes[:, 1]
    for side in (0, 1):
        goes[clash & ~committed[:, side], side] = False
    stops = release_cycles(conflicts.pairs, ctrl & ~goes, ctrl, committed, entry)
    rows, gaps = [], []
    for side in (0, 1):
        stop = stops[:, side]
        rows.append(np.stack([conflicts.pairs[stop, side], np.full(int(stop.sum()), -1)], 1))
        gaps.append(np.maximum(entry[stop, side], 0.0))
    return stops, np.concatenate(rows).astype(np.int64), np.concatenate(gaps)

"""The future-conflict label (docs/risk.md).

Step t of a vehicle is positive when, at some step in ``(t, t + horizon]``, the vehicle is in a
collision or its time-to-collision to a *vehicle* leader is below ``ttc_threshold_s``
(defaults: 1.5 s within 3 s). Virtual obstacles (stop lines, conflict points) do not count:
approaching a stop line is not a conflict with another road user. Steps whose horizon runs past
the end of the recording are censored (``valid`` False); a vehicle that leaves the network
before the horizon ends had no conflict after leaving.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import LabelConfig
from rarl_safe.risk.scene import CheckedScene

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def time_to_collision_s(scene: CheckedScene) -> FloatArray:
    """(N,) smallest TTC to a vehicle leader [s]; inf with no leader or an opening gap."""
    ttc = np.full(scene.n, np.inf)
    veh = scene.pairs[:, 1] >= 0
    follower, leader = scene.pairs[veh, 0], scene.pairs[veh, 1]
    closing = scene.speed_mps[follower] - scene.speed_mps[leader]
    approaching = closing > 0.0
    pair_ttc = np.where(approaching, scene.gap_m[veh] / np.where(approaching, closing, 1.0),
                        np.inf)
    np.minimum.at(ttc, follower, pair_ttc)
    return ttc


def conflict_events(ttc_s: FloatArray, collided: BoolArray, cfg: LabelConfig) -> BoolArray:
    """(T, N) whether each vehicle is in a conflict at each step (absent vehicles: pass inf
    and False)."""
    return np.asarray(collided, dtype=bool) | (np.asarray(ttc_s) < cfg.ttc_threshold_s)


def future_conflict_labels(events: BoolArray, present: BoolArray, dt_s: float,
                           cfg: LabelConfig) -> tuple[NDArray[np.int8], BoolArray]:
    """(T, N) labels and validity from (T, N) conflict events and presence masks.

    ``labels[t, i] = any(events[t + 1 : t + h + 1, i])`` with ``h = round(horizon / dt)``;
    ``valid`` is False where vehicle i is absent at t or the horizon is censored.
    """
    ev = np.asarray(events, dtype=bool) & np.asarray(present, dtype=bool)
    steps = ev.shape[0]
    h = max(round(cfg.horizon_s / dt_s), 1)
    cumulative = np.concatenate([np.zeros((1, ev.shape[1]), dtype=np.int64),
                                 np.cumsum(ev, axis=0)])
    t = np.arange(steps)
    end = np.minimum(t + h + 1, steps)  # events[t+1 : end] -> cumulative[end] - cumulative[t+1]
    count = cumulative[end] - cumulative[np.minimum(t + 1, steps)]
    labels = (count > 0).astype(np.int8)
    valid = np.asarray(present, dtype=bool) & (t + h <= steps - 1)[:, None]
    return labels, valid

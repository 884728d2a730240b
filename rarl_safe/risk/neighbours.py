"""Neighbourhood features: density, neighbour speed variance, occlusion, neighbour aggressiveness.

Neighbours of a vehicle are the other vehicles within ``neighbourhood_radius_m`` of its front
bumper (Euclidean). Up to :data:`DENSE_MAX` vehicles one compiled loop goes over all (N, N)
distances and, for the occlusion, over each vehicle's neighbour pairs (inside the step's one
kernel call, ``kernels.features.extract_kernel``; :func:`dense_neighbourhood` runs it alone);
above, the neighbour pairs come from a grid of cells of the radius's size, sorted by cell
(O(N log N)), and each vehicle's neighbours are packed into a (N, width) table. Both write the
same values into columns 3, 4, 6 and 7 of the feature matrix (the speed variance's sums
differ in rounding only).

* density: the other vehicles within the radius, per km of the window ``2 R`` and per lane
  occupied in it (the distinct lane indices of the vehicle and its neighbours);
* speed variance over the vehicle and its neighbours (0 when alone);
* occluded share: a neighbour ``k`` is unobserved if it is beyond ``sensor_range_m`` or some
  other neighbour ``j`` closer to the observer covers its bearing, i.e. the bearings differ
  by less than ``atan(half_width / d_j)`` (occluders are discs of the configured half-width);
* neighbour aggressiveness: the largest score among the neighbours (0 for AVs).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import FeatureConfig
from rarl_safe.risk.kernels.features import DENSE_MAX, dense_neighbourhood_kernel
from rarl_safe.risk.scene import CheckedScene

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

__all__ = ["AGGRESSIVE", "DENSE_MAX", "DENSITY", "OCCLUDED", "SPEED_VAR", "dense_neighbourhood",
           "neighbour_pairs", "sparse_neighbourhood"]
DENSITY, SPEED_VAR, OCCLUDED, AGGRESSIVE = 3, 4, 6, 7
"""Columns of the neighbourhood features in ``FEATURE_NAMES``."""


def dense_neighbourhood(scene: CheckedScene, cfg: FeatureConfig, score: FloatArray,
                        out: FloatArray) -> None:
    """Neighbourhood features of up to :data:`DENSE_MAX` vehicles into ``out`` (N, F), from
    the (N,) aggressiveness scores (0 for AVs): the dense part of the step's kernel alone
    (``kernels.features``; the speed moments' sums in BLAS's order, as the recorded results
    have them)."""
    radius = cfg.neighbourhood_radius_m
    dense_neighbourhood_kernel(scene.xy_m, scene.lane_index,
                               np.asarray(score, dtype=float, order="C"), scene.speed_mps,
                               radius, cfg.vehicle_half_width_m**2, cfg.sensor_range_m,
                               2.0 * radius / 1000.0, out)


def neighbour_pairs(xy: FloatArray, radius: float) -> tuple[IntArray, IntArray, FloatArray]:
    """All ordered pairs ``(i, k)``, ``i != k``, within ``radius``, sorted by ``i`` then ``k``,
    and their distances, from a grid of cells slightly larger than the radius (a pair within
    the radius lies in the same or an adjacent cell)."""
    n = xy.shape[0]
    cell = np.floor(xy / (radius * (1.0 + 1e-6))).astype(np.int64)
    cell -= cell.min(axis=0)
    width = int(cell[:, 1].max()) + 3
    key = (cell[:, 0] + 1) * width + cell[:, 1] + 1
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    rows_parts, cols_parts = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            target = key + dx * width + dy
            lo = np.searchsorted(sorted_key, target, side="left")
            hi = np.searchsorted(sorted_key, target, side="right")
            count = hi - lo
            rows = np.repeat(np.arange(n), count)
            start = np.cumsum(count) - count
            slot = np.arange(rows.size) - start[rows] + lo[rows]
            rows_parts.append(rows)
            cols_parts.append(order[slot])
    rows, cols = np.concatenate(rows_parts), np.concatenate(cols_parts)
    delta = xy[rows] - xy[cols]
    dist = np.sqrt((delta * delta).sum(axis=1))
    keep = (dist <= radius) & (rows != cols)
    rows, cols, dist = rows[keep], cols[keep], dist[keep]
    ordered = np.argsort(rows * n + cols, kind="stable")
    return rows[ordered], cols[ordered], dist[ordered]


def sparse_neighbourhood(scene: CheckedScene, cfg: FeatureConfig, score: FloatArray,
                         out: FloatArray) -> None:
    """Neighbourhood features of any number of vehicles into ``out`` (N, F), from the sorted
    neighbour pairs (O(N log N) plus the packed occlusion test, O(N width^2))."""
    n = scene.n
    out[:, [DENSITY, SPEED_VAR, OCCLUDED, AGGRESSIVE]] = 0.0
    rows, cols, pair_dist = neighbour_pairs(scene.xy_m, cfg.neighbourhood_radius_m)
    speed, lane = scene.speed_mps, scene.lane_index
    count = np.bincount(rows, minlength=n)
    size = count + 1.0
    mean = (speed + np.bincount(rows, weights=speed[cols], minlength=n)) / size
    second = (speed * speed + np.bincount(rows, weights=speed[cols] ** 2, minlength=n)) / size
    out[:, SPEED_VAR] = np.maximum(second - mean * mean, 0.0)
    n_lanes = int(lane.max(initial=0)) + 1
    seen = np.zeros((n, n_lanes), dtype=bool)
    seen[np.arange(n), lane] = True
    seen[rows, lane[cols]] = True
    window_km = 2.0 * cfg.neighbourhood_radius_m / 1000.0
    out[:, DENSITY] = count / window_km / seen.sum(axis=1)
    np.maximum.at(out[:, AGGRESSIVE], rows, score[cols])
    if rows.size == 0:
        return
    width = int(count.max())
    start = np.cumsum(count) - count
    slot = np.arange(rows.size) - start[rows]
    nb = np.zeros((n, width), dtype=np.int64)
    valid = np.zeros((n, width), dtype=bool)
    d = np.full((n, width), np.inf)
    nb[rows, slot] = cols
    valid[rows, slot] = True
    d[rows, slot] = pair_dist
    delta = scene.xy_m[nb] - scene.xy_m[:, None, :]
    bearing = np.arctan2(delta[..., 1], delta[..., 0])
    half_angle = np.arctan2(cfg.vehicle_half_width_m, np.where(valid, d, 1.0))
    # sep[i, k, j]: bearing difference of neighbour k and candidate occluder j, wrapped to [0, pi]
    sep = np.abs((bearing[:, :, None] - bearing[:, None, :] + np.pi) % (2.0 * np.pi) - np.pi)
    hidden = (valid[:, None, :] & (d[:, None, :] < d[:, :, None])
              & (sep < half_angle[:, None, :])).any(axis=2)
    unobserved = valid & (hidden | (d > cfg.sensor_range_m))
    has = count > 0
    out[has, OCCLUDED] = unobserved.sum(axis=1)[has] / count[has]

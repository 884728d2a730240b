"""Neighbourhood features: density, neighbour speed variance, occlusion, neighbour aggressiveness.

Neighbours of a vehicle are the other vehicles within ``neighbourhood_radius_m`` of its front
bumper (Euclidean). Up to :data:`DENSE_MAX` vehicles everything is computed on dense (N, N)
and (N, N, N) arrays (the fewest numpy calls); above, the neighbour pairs come from a grid of
cells of the radius's size, sorted by cell (O(N log N)), and each vehicle's neighbours are
packed into a (N, width) table. Both write the same values into columns 3, 4, 6 and 7 of the
feature matrix (the speed variance's sums differ in rounding only).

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
from rarl_safe.risk.scene import CheckedScene

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

DENSE_MAX = 48
"""Up to this many vehicles the neighbourhood uses dense (N, N, N) arrays."""
DENSITY, SPEED_VAR, OCCLUDED, AGGRESSIVE = 3, 4, 6, 7
"""Columns of the neighbourhood features in ``FEATURE_NAMES``."""

_OFF_DIAGONAL: dict[int, BoolArray] = {}
_LANE_HOT: dict[bytes, FloatArray] = {}


def _off_diagonal(n: int) -> BoolArray:
    mask = _OFF_DIAGONAL.get(n)
    if mask is None:
        mask = ~np.eye(n, dtype=bool)
        _OFF_DIAGONAL[n] = mask
    return mask


def _lane_one_hot(lane: IntArray) -> FloatArray:
    """(N, L) one-hot lane indices as floats (cached per lane vector: lanes rarely change)."""
    key = lane.tobytes()
    hot = _LANE_HOT.get(key)
    if hot is None:
        if len(_LANE_HOT) > 256:  # scenes vary: keep the cache bounded
            _LANE_HOT.clear()
        hot = np.asarray(lane[:, None] == np.arange(int(lane.max(initial=0)) + 1), dtype=float)
        hot.flags.writeable = False
        _LANE_HOT[key] = hot
    return hot


def dense_neighbourhood(scene: CheckedScene, cfg: FeatureConfig, score: FloatArray,
                        out: FloatArray) -> None:
    """Neighbourhood features of up to :data:`DENSE_MAX` vehicles into ``out`` (N, F).

    At these sizes the cost is the number of numpy calls and the (N, N, N) reductions, so
    the symmetric (N, N) matrices are reduced along their first axis (the fast one) and the
    occlusion test is laid out with the occluder first, so that its reduction over the
    occluders runs along the first axis too.
    """
    n = scene.n
    if n == 0:
        return
    xy, speed = scene.xy_m, scene.speed_mps
    # [i, k]: from k to i, as one subtraction of complex numbers x + iy (componentwise, so
    # the same values as subtracting x and y apart)
    as_complex = np.ascontiguousarray(xy).view(np.complex128)  # (N, 1)
    delta = (as_complex - as_complex.T).view(np.float64).reshape(n, n, 2)
    dist = delta * delta
    dist = dist[:, :, 0] + dist[:, :, 1]
    np.sqrt(dist, out=dist)  # exactly symmetric: x_k - x_i = -(x_i - x_k) in floating point
    within = dist <= cfg.neighbourhood_radius_m  # a vehicle is within its own radius
    near = within & _off_diagonal(n)
    group = within.astype(float)
    size = np.add.reduce(group, axis=0)  # symmetric: the column sums are the row sums (exact)
    count = size - 1.0
    window_km = 2.0 * cfg.neighbourhood_radius_m / 1000.0
    lanes = np.add.reduce(group @ _lane_one_hot(scene.lane_index) > 0.0, axis=1)
    np.divide(count / window_km, lanes, out=out[:, DENSITY])
    mean = group @ speed
    mean /= size
    var = group @ (speed * speed)
    var /= size
    var -= mean * mean
    np.maximum(var, 0.0, out=out[:, SPEED_VAR])
    # Occlusion: k is hidden from i by a closer j when the angle between the unit vectors
    # i->k and i->j is below atan(w / d_ij), i.e. their dot product exceeds
    # cos atan(w / d_ij) = d_ij / sqrt(d_ij^2 + w^2). (Both vectors are negated here: the
    # dot product is the same.) Only neighbours j occlude: a j beyond the radius is farther
    # than any neighbour k, and j = i has a zero unit vector (dot 0, not above cos 0 = 0).
    unit = delta
    unit /= np.maximum(dist, 1e-9)[:, :, None]  # delta is not read again
    cosine = unit @ unit.transpose(0, 2, 1)  # [i, k, j]
    cos_half = dist * dist
    cos_half += cfg.vehicle_half_width_m**2
    np.sqrt(cos_half, out=cos_half)
    np.divide(dist, cos_half, out=cos_half)
    # covers[j, i, k]: j covers k's bearing as seen from i; k is hidden when the closest such
    # j is closer than k (occluder first: the minimum over j is a fast reduction; dist[j, i]
    # is d_ij, dist being symmetric)
    covers = np.greater(cosine.transpose(2, 0, 1), cos_half.T[:, :, None])
    closest = np.minimum.reduce(np.where(covers, dist[:, :, None], np.inf), axis=0)
    hidden = closest < dist
    hidden |= dist > cfg.sensor_range_m
    hidden &= near
    np.divide(np.add.reduce(hidden, axis=1), np.maximum(count, 1.0), out=out[:, OCCLUDED])
    # near is symmetric: column k lists the vehicles k is a neighbour of
    out[:, AGGRESSIVE] = np.maximum.reduce(np.where(near, score[:, None], 0.0), axis=0)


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

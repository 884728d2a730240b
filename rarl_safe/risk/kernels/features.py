"""Compiled (numba) kernels of the feature extraction (``features.py``, ``neighbours.py``).

At the scene sizes of a rollout (tens of vehicles) the cost of a step was the number of calls
(numpy's 1.5-3 us each, numba's dispatch 0.1-0.3 us per argument), not the arithmetic, so
one call, :func:`extract_kernel`, does a whole step up to :data:`DENSE_MAX` vehicles: the
per-relation features, each vehicle's closest vehicle leader, the humans' IDM posterior
update (``kernels.idm``) and the dense neighbourhood. The per-config constants travel as one
float64 array (:func:`pack_features`, layout ``F_*``).

``tests/risk/reference_features.py`` keeps the numpy implementation; the kernels perform its
floating-point operations in the same order, except the posterior score's weighted sum (a
plain loop: last bits) and the posterior weights below 2^-1022, taken as 0
(``kernels.idm``), with these rules:

* numpy's ``maximum(a, b)`` is ``a >= b or isnan(a) ? a : b`` (``minimum`` alike): the
  kernels write ``b if a < b else a``, the same on ties (the sign of a zero) and for NaN;
* the occlusion test's dot products and the neighbour speed moments came from BLAS's
  products: the kernels follow their order (``kernels.blas``: a fused multiply-add, and
  ``dgemv_t``'s lanes), so a rounding cannot flip a comparison at its boundary;
* sums that numpy reduces itself follow its pairwise order
  (:func:`~rarl_safe.risk.kernels.sum.pairwise_sum`), and ``exp``/``log`` are the C
  library's, which numpy calls too where it has no SIMD version of its own (float64 on CPUs
  without AVX-512, as here).

Validation stays in Python, before the kernels. Every kernel is ``cache=True``: the compile
time (seconds) is paid once per machine, later processes load the cached code.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from rarl_safe.risk.kernels.blas import fma
from rarl_safe.risk.kernels.idm import SCORE, STATE_EXTRA, update_humans

FloatArray = NDArray[np.float64]

__all__ = ["DENSE_MAX", "dense_neighbourhood_kernel", "extract_kernel", "pack_features",
           "scene_values_ok"]

DENSE_MAX = 256
"""Up to this many vehicles the neighbourhood loops over all (N, N) pairs: compiled, that
beats the grid at every size measured up to N = 1000 (docs/risk.md, Speed); 256 keeps the
(N, N) matrix small and the tests' numpy reference of the dense path fast."""

# layout of the packed constants (pack_features)
(F_OBSTACLES, F_MIN_GAP, F_STANDSTILL, F_RESPONSE, F_TWO_BRAKE, F_TWO_LEADER_BRAKE, F_INITIAL,
 F_UPPER, F_LOWER, F_RADIUS, F_HALF_WIDTH_SQ, F_SENSOR, F_WINDOW_KM, F_SIZE) = (
    0, 1, 2, 3, 4, 5, 6, 10, 14, 18, 19, 20, 21, 22)


def pack_features(include_obstacles: bool, min_gap_m: float, standstill_gap_m: float,
                  response_time_s: float, two_brake: float, two_leader_brake: float,
                  initial: FloatArray, upper: FloatArray, lower: FloatArray, radius_m: float,
                  half_width_m: float, sensor_range_m: float) -> FloatArray:
    """The kernels' constants of one feature config (``features.LeaderConstants`` and the
    neighbourhood's): flags and scalars, the (4,) start and clip bounds of the per-relation
    (inverse TTC, -headway, DRAC, -barrier), then radius, squared half-width, sensor range and
    the density window ``2 R`` in km."""
    out = np.empty(F_SIZE)
    out[:F_INITIAL] = (float(include_obstacles), min_gap_m, standstill_gap_m, response_time_s,
                       two_brake, two_leader_brake)
    out[F_INITIAL:F_UPPER] = initial
    out[F_UPPER:F_LOWER] = upper
    out[F_LOWER:F_RADIUS] = lower
    out[F_RADIUS:] = (radius_m, half_width_m**2, sensor_range_m, 2.0 * radius_m / 1000.0)
    return out


@njit(cache=True)
def scene_values_ok(speed: Any, accel: Any, xy: Any, lane: Any, pairs: Any, gap: Any) -> bool:
    """Whether the values of a scene of consistent shapes are valid (``scene.check_scene``):
    speeds and gaps finite and >= 0, accelerations and positions finite, lanes >= 0, pair
    indices in range (leader -1 = obstacle). NaN fails every comparison."""
    n = speed.shape[0]
    for i in range(n):
        if not (0.0 <= speed[i] < np.inf and -np.inf < accel[i] < np.inf
                and -np.inf < xy[i, 0] < np.inf and -np.inf < xy[i, 1] < np.inf
                and lane[i] >= 0):
            return False
    for r in range(pairs.shape[0]):
        if not (0 <= pairs[r, 0] < n and -1 <= pairs[r, 1] < n and 0.0 <= gap[r] < np.inf):
            return False
    return True


@njit(cache=True)
def _relations(pairs: Any, gap_m: Any, speed_mps: Any, consts: Any, out: Any,
               lead_gap_m: Any, closing_mps: Any, has_leader: Any) -> None:  # pragma: no cover
    """Per-relation features (``features.LeaderConstants``), worst over each vehicle's leaders,
    into columns 0, 1, 2, 5 of ``out`` (N, F), and each vehicle's closest vehicle leader (the
    reference's ``leader_features`` and ``closest_vehicle_leader``): gap (0 without one),
    closing speed, whether it has one (obstacles are not what a human's car-following reacts
    to)."""
    n = out.shape[0]
    include_obstacles = consts[F_OBSTACLES] != 0.0
    min_gap_m, standstill_gap_m = consts[F_MIN_GAP], consts[F_STANDSTILL]
    response_time_s = consts[F_RESPONSE]
    two_brake, two_leader_brake = consts[F_TWO_BRAKE], consts[F_TWO_LEADER_BRAKE]
    initial = consts[F_INITIAL:F_UPPER]
    upper = consts[F_UPPER:F_LOWER]
    lower = consts[F_LOWER:F_RADIUS]
    acc = np.empty((n, 4))
    for i in range(n):
        for c in range(4):
            acc[i, c] = initial[c]
        lead_gap_m[i] = np.inf
    rel = np.empty(4)
    for r in range(pairs.shape[0]):
        f, lead = pairs[r, 0], pairs[r, 1]
        v_f = speed_mps[f]
        v_l = speed_mps[lead] if lead >= 0 else 0.0  # an obstacle stands still
        diff = v_f - v_l
        g = gap_m[r]
        if lead >= 0 and g < lead_gap_m[f]:
            lead_gap_m[f] = g
        if lead < 0 and not include_obstacles:
            continue
        closing = 0.0 if diff < 0.0 else diff  # an opening gap is no collision course
        floored = min_gap_m if g < min_gap_m else g
        rel[0] = closing / floored
        rel[2] = closing * closing / (2.0 * floored)
        rel[1] = -g / v_f if v_f > 0.0 else lower[1]  # at standstill: the headway cap
        braking = v_f * v_f / two_brake - v_l * v_l / two_leader_brake
        required = standstill_gap_m + response_time_s * v_f + (0.0 if braking < 0.0
                                                                else braking)
        rel[3] = required - g
        for c in range(4):
            x = rel[c]
            if x > upper[c]:
                x = upper[c]
            if x < lower[c]:
                x = lower[c]
            if x > acc[f, c] or x != x:
                acc[f, c] = x
    for i in range(n):
        out[i, 0] = acc[i, 0]
        out[i, 1] = acc[i, 1] * -1.0
        out[i, 2] = acc[i, 2]
        out[i, 5] = acc[i, 3] * -1.0
        closing_mps[i] = 0.0
    for r in range(pairs.shape[0]):  # the last relation at the closest gap gives the closing
        f, lead = pairs[r, 0], pairs[r, 1]
        if lead >= 0 and gap_m[r] == lead_gap_m[f]:
            closing_mps[f] = speed_mps[f] - speed_mps[lead]
    for i in range(n):
        has_leader[i] = lead_gap_m[i] < np.inf
        if not has_leader[i]:
            lead_gap_m[i] = 0.0


@njit(cache=True)
def _neighbourhood(xy: Any, lane: Any, score: Any, speed: Any, radius_m: float,
                   half_width_sq_m2: float, sensor_range_m: float, window_km: float,
                   out: Any) -> None:  # pragma: no cover - compiled
    """Density, speed variance, occluded share and neighbour aggressiveness of N vehicles into
    columns 3, 4, 6 and 7 of ``out`` (N, F), from all (N, N) distances."""
    n = xy.shape[0]
    speed_sq = np.empty(n)
    for i in range(n):
        speed_sq[i] = speed[i] * speed[i]
    # per pair, once: the reference's (N, N) distance, and for neighbours the unit vector
    # from k to i (its delta[i, k] = xy[i] - xy[k] over max(d, 1e-9); from i to k exactly the
    # negative, up to the sign of a zero, which no comparison sees) and the occluder's
    # cos atan(w / d) = d / sqrt(d^2 + w^2)
    dist = np.empty((n, n))
    unit_x = np.empty((n, n))
    unit_y = np.empty((n, n))
    cos_half = np.empty((n, n))
    for i in range(n):  # symmetric, exactly: (x_k - x_i)^2 = (x_i - x_k)^2
        dist[i, i] = 0.0
        for k in range(i + 1, n):
            dx = xy[i, 0] - xy[k, 0]
            dy = xy[i, 1] - xy[k, 1]
            d = np.sqrt(dx * dx + dy * dy)
            dist[i, k] = d
            dist[k, i] = d
            if d <= radius_m:
                floor = 1e-9 if d < 1e-9 else d
                ux = dx / floor
                uy = dy / floor
                unit_x[i, k] = ux
                unit_y[i, k] = uy
                unit_x[k, i] = -ux
                unit_y[k, i] = -uy
                c = d / np.sqrt(d * d + half_width_sq_m2)
                cos_half[i, k] = c
                cos_half[k, i] = c
    n_lanes = 1
    for i in range(n):
        if lane[i] + 1 > n_lanes:
            n_lanes = lane[i] + 1
    seen = np.zeros(n_lanes, dtype=np.bool_)
    # vehicle i's neighbours, packed (contiguous for the occlusion loop)
    nb_d = np.empty(n)
    nb_x = np.empty(n)
    nb_y = np.empty(n)
    nb_cos = np.empty(n)
    for i in range(n):
        seen[:] = False
        m = 0
        lanes = 0
        total = 0.0
        first = 0.0  # the sums of the speeds and of their squares over i and its neighbours
        second = 0.0
        best = 0.0
        for k in range(n):
            d = dist[i, k]
            if d <= radius_m:
                total += 1.0
                first += speed[k]
                second += speed_sq[k]
                if not seen[lane[k]]:
                    seen[lane[k]] = True
                    lanes += 1
                if k != i:
                    nb_d[m] = d
                    nb_x[m] = unit_x[i, k]
                    nb_y[m] = unit_y[i, k]
                    nb_cos[m] = cos_half[i, k]
                    m += 1
                    if score[k] > best:
                        best = score[k]
        count = total - 1.0
        out[i, 3] = count / window_km / lanes
        mean = first / total
        var = second / total
        var -= mean * mean
        out[i, 4] = 0.0 if var < 0.0 else var
        out[i, 7] = best
        # k is hidden from i when beyond the sensor range, or when a neighbour j closer to i
        # covers its bearing: cos(angle i->k, i->j) > cos atan(w / d_ij). Only neighbours can
        # occlude (any other j is farther than every neighbour k; j = i has a zero unit vector
        # and cos 0 = 0, never above it). The test over j has no branch, so it vectorises.
        hidden = 0
        for a in range(m):
            d_k = nb_d[a]
            if d_k > sensor_range_m:
                hidden += 1
                continue
            u0, u1 = nb_x[a], nb_y[a]
            covered = False
            for b in range(m):
                covered |= (nb_d[b] < d_k) & (fma(u1, nb_y[b], u0 * nb_x[b]) > nb_cos[b])
            hidden += covered
        out[i, 6] = hidden / (1.0 if count < 1.0 else count)


@njit(cache=True)
def dense_neighbourhood_kernel(xy: Any, lane: Any, score: Any, speed: Any, radius_m: float,
                               half_width_sq_m2: float, sensor_range_m: float,
                               window_km: float, out: Any) -> None:  # pragma: no cover
    """The dense neighbourhood features alone (``neighbours.dense_neighbourhood``)."""
    _neighbourhood(xy, lane, score, speed, radius_m, half_width_sq_m2, sensor_range_m,
                   window_km, out)


@njit(cache=True)
def extract_kernel(speed: Any, accel: Any, xy: Any, lane: Any, pairs: Any, gap: Any,
                   humans: Any, old_state: Any, consts: Any, idm: Any, out: Any,
                   state: Any) -> None:  # pragma: no cover - compiled
    """One step of ``FeatureExtractor.extract``: the (N, F) features into ``out`` (all but the
    neighbourhood columns above :data:`DENSE_MAX` vehicles) and the humans' new tracker state
    into ``state`` (``kernels.idm``). ``humans`` (2, H): each human's row in the scene and in
    ``old_state`` (-1: new)."""
    n = speed.shape[0]
    lead_gap = np.empty(n)
    closing = np.empty(n)
    has_leader = np.empty(n, dtype=np.bool_)
    _relations(pairs, gap, speed, consts, out, lead_gap, closing, has_leader)
    rows = humans[0]
    update_humans(old_state, humans[1], rows, speed, accel, closing, lead_gap, has_leader,
                  idm, state)
    if n <= DENSE_MAX:
        score = np.zeros(n)
        column = state.shape[1] - STATE_EXTRA + SCORE
        for h in range(rows.shape[0]):
            score[rows[h]] = state[h, column]
        _neighbourhood(xy, lane, score, speed, consts[F_RADIUS], consts[F_HALF_WIDTH_SQ],
                       consts[F_SENSOR], consts[F_WINDOW_KM], out)

"""Compiled (numba) kernels of the feature extraction (``features.py``, ``neighbours.py``,
``aggressiveness.py``).

At the scene sizes of a rollout (tens of vehicles) the numpy implementation's cost was the
number of numpy calls (about 1.5-3 us each), not the arithmetic; these kernels do the same
arithmetic as plain loops. They perform the numpy implementation's floating-point operations
in the same order (``tests/risk/reference_features.py`` keeps that implementation; the tests
compare the two bit for bit), with these rules:

* numpy's ``maximum(a, b)`` is ``a >= b or isnan(a) ? a : b`` (``minimum`` alike): the
  kernels write ``b if a < b else a``, the same on ties (the sign of a zero) and for NaN;
* the occlusion test's dot products came from BLAS's matrix product, which computes
  ``u0 v0 + u1 v1`` as ``fma(u1, v1, u0 v0)``: the kernel does the same (:func:`_fma`, one
  rounding less than the plain expression; a different rounding could flip the comparison
  exactly at its boundary);
* what numpy computes through BLAS matrix-vector products (the neighbour speed moments, the
  posterior score) stays in numpy in the callers: BLAS's summation order is the library's;
* sums that numpy reduces itself follow its pairwise order
  (:func:`~rarl_safe.risk._kernels_sum.pairwise_sum`), and
  ``exp``/``log`` are the C library's, which numpy calls too where it has no SIMD version of
  its own (float64 on CPUs without AVX-512, as here; with AVX-512 numpy's may differ in the
  last bit, and the equality tests would show it).

Validation stays in Python, before the kernels. Every kernel is ``cache=True``: the compile
time (a few seconds) is paid once per machine, later processes load the cached code.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from llvmlite import ir  # type: ignore[import-untyped]
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from rarl_safe.risk._kernels_sum import pairwise_sum

__all__ = ["EMERGENCY_DECEL_MPS2", "dense_neighbourhood_kernel", "idm_log_posterior_kernel",
           "idm_predict_kernel", "previous_state_kernel", "relation_kernel",
           "scene_values_ok", "speed_variance_kernel"]


#: Harder braking than this is never predicted [m/s^2] (SUMO's default emergencyDecel).
EMERGENCY_DECEL_MPS2 = 9.0


def _fma_typer(typingctx: Any, a: Any, b: Any, c: Any) -> Any:
    """``a * b + c`` with one rounding (LLVM's ``llvm.fma.f64``; the FMA instruction where the
    CPU has one, a correctly rounded library call elsewhere)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]),
                                            "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


_fma: Any = intrinsic(_fma_typer)  # called inside kernels as _fma(a, b, c)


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
def dense_neighbourhood_kernel(xy: Any, lane: Any, score: Any, speed: Any, radius_m: float,
                               half_width_sq_m2: float, sensor_range_m: float,
                               window_km: float, group: Any, size: Any, speed_sq: Any,
                               out: Any) -> None:
    """Density, occluded share and neighbour aggressiveness of N vehicles into columns 3, 6
    and 7 of ``out`` (N, F); for the caller's speed moments, ``group`` (N, N) 1.0 where
    within the radius (the vehicle itself included), ``size`` (N,) its row sums and
    ``speed_sq`` the squared speeds."""
    n = xy.shape[0]
    for i in range(n):
        speed_sq[i] = speed[i] * speed[i]
    dist = np.empty((n, n))
    for i in range(n):  # symmetric, exactly: (x_k - x_i)^2 = (x_i - x_k)^2
        dist[i, i] = 0.0
        for k in range(i + 1, n):
            dx = xy[i, 0] - xy[k, 0]
            dy = xy[i, 1] - xy[k, 1]
            d = np.sqrt(dx * dx + dy * dy)
            dist[i, k] = d
            dist[k, i] = d
    n_lanes = 1
    for i in range(n):
        if lane[i] + 1 > n_lanes:
            n_lanes = lane[i] + 1
    seen = np.zeros(n_lanes, dtype=np.bool_)
    # vehicle i's neighbours, packed: distance, unit vector from the neighbour to i (numpy's
    # delta[i, k] = xy[i] - xy[k] over max(d, 1e-9)) and cos atan(w / d) = d / sqrt(d^2 + w^2)
    nb_d = np.empty(n)
    nb_x = np.empty(n)
    nb_y = np.empty(n)
    nb_cos = np.empty(n)
    for i in range(n):
        seen[:] = False
        m = 0
        lanes = 0
        total = 0.0
        best = 0.0
        for k in range(n):
            d = dist[i, k]
            if d <= radius_m:
                group[i, k] = 1.0
                total += 1.0
                if not seen[lane[k]]:
                    seen[lane[k]] = True
                    lanes += 1
                if k != i:
                    floor = 1e-9 if d < 1e-9 else d
                    nb_d[m] = d
                    nb_x[m] = (xy[i, 0] - xy[k, 0]) / floor
                    nb_y[m] = (xy[i, 1] - xy[k, 1]) / floor
                    nb_cos[m] = d / np.sqrt(d * d + half_width_sq_m2)
                    m += 1
                    if score[k] > best:
                        best = score[k]
            else:
                group[i, k] = 0.0
        size[i] = total
        count = total - 1.0
        out[i, 3] = count / window_km / lanes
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
                covered |= (nb_d[b] < d_k) & (_fma(u1, nb_y[b], u0 * nb_x[b]) > nb_cos[b])
            hidden += covered
        out[i, 6] = hidden / (1.0 if count < 1.0 else count)


@njit(cache=True)
def speed_variance_kernel(first: Any, second: Any, size: Any, out: Any) -> None:
    """Column 4 of ``out``: the neighbourhood speed variance ``max(E[v^2] - E[v]^2, 0)`` from
    the (N,) sums of speeds and of squared speeds over ``size`` vehicles each."""
    for i in range(size.shape[0]):
        mean = first[i] / size[i]
        var = second[i] / size[i]
        var -= mean * mean
        out[i, 4] = 0.0 if var < 0.0 else var


@njit(cache=True)
def relation_kernel(pairs: Any, gap_m: Any, speed_mps: Any, include_obstacles: bool,
                    min_gap_m: float, standstill_gap_m: float, response_time_s: float,
                    two_brake: float, two_leader_brake: float, initial: Any, upper: Any,
                    lower: Any, out: Any, lead_gap_m: Any, closing_mps: Any,
                    has_leader: Any) -> None:
    """Per-relation features (``features.LeaderConstants``), worst over each vehicle's leaders,
    into columns 0, 1, 2, 5 of ``out`` (N, F), and each vehicle's closest vehicle leader (the
    reference's ``leader_features`` and ``closest_vehicle_leader``): gap (0 without one),
    closing speed, whether it has one (obstacles are not what a human's car-following reacts
    to). ``initial``, ``upper``, ``lower``: the (4,) start and clip bounds of the (inverse
    TTC, -headway, DRAC, -barrier) maxima."""
    n = out.shape[0]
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
def _idm(v: float, v_closing: float, gap_floor: float, has: bool, g: int, grid: Any,
         standstill_gap_m: float) -> float:
    """IDM acceleration at speed ``v`` under grid parameters ``grid[:, g]`` (desired speed,
    headway, maximum acceleration, ``2 sqrt(a_max b)``); ``v_closing`` = v times the closing
    speed, ``gap_floor`` = the gap floored at 0.1 m."""
    ratio = v / grid[0, g]
    ratio *= ratio
    ratio *= ratio  # (v / v0)^4 by two squarings
    free = 1.0 - ratio
    if has:  # numpy multiplied the interaction term by 0 without a leader: free - 0 = free
        term = v * grid[1, g] + v_closing / grid[3, g]
        if term <= 0.0:  # numpy's maximum(0, term): 0 on a tie
            term = 0.0
        term += standstill_gap_m
        term /= gap_floor
        term *= term
        free -= term
    free *= grid[2, g]
    return -EMERGENCY_DECEL_MPS2 if free < -EMERGENCY_DECEL_MPS2 else free


@njit(cache=True)
def idm_predict_kernel(speed: Any, closing: Any, gap: Any, has_leader: Any, grid: Any,
                       standstill_gap_m: float, out: Any) -> None:
    """(H, G) IDM acceleration of H vehicles under each of the G grid parameters (``grid``
    (4, G): desired speed, headway, maximum acceleration, ``2 sqrt(a_max b)``)."""
    for h in range(speed.shape[0]):
        v = speed[h]
        v_closing = v * closing[h]
        gap_floor = 0.1 if gap[h] < 0.1 else gap[h]
        for g in range(grid.shape[1]):
            out[h, g] = _idm(v, v_closing, gap_floor, has_leader[h], g, grid, standstill_gap_m)


@njit(cache=True)
def idm_log_posterior_kernel(log_prior: Any, speed: Any, closing: Any, gap: Any,
                             has_leader: Any, accel: Any, grid: Any, standstill_gap_m: float,
                             accel_noise_mps2: float, forgetting: float, log_post: Any,
                             unnormalised: Any, total: Any) -> None:
    """One observed acceleration per vehicle (``AggressivenessTracker._absorb``): the (H, G)
    normalised log-posterior, the exponentials of the max-shifted one (``unnormalised``) and
    their (H,) row sums ``total``; ``grid`` as in :func:`idm_predict_kernel`."""
    keep = 1.0 - forgetting
    n_grid = grid.shape[1]
    for h in range(speed.shape[0]):
        v = speed[h]
        v_closing = v * closing[h]
        gap_floor = 0.1 if gap[h] < 0.1 else gap[h]
        a = accel[h]
        row = log_post[h]
        prior = log_prior[h]
        for g in range(n_grid):
            pred = _idm(v, v_closing, gap_floor, has_leader[h], g, grid, standstill_gap_m)
            resid = (a - pred) / accel_noise_mps2
            resid *= resid
            resid *= 0.5
            row[g] = keep * prior[g] - resid
        top = -np.inf
        for g in range(n_grid):
            if row[g] > top or row[g] != row[g]:  # numpy's maximum keeps a NaN
                top = row[g]
        exp_row = unnormalised[h]
        for g in range(n_grid):
            u = row[g] - top
            row[g] = u
            # exp(u) rounds to +0 below about -745.13: skip libm's slow underflow path
            exp_row[g] = np.exp(u) if u >= -746.0 else 0.0
        total[h] = pairwise_sum(exp_row)  # the row is exactly n_grid long
        log_total = np.log(total[h])
        for g in range(n_grid):
            row[g] -= log_total


@njit(cache=True)
def previous_state_kernel(speed: Any, closing: Any, gap: Any, has_leader: Any, prev: Any,
                          prev_has: Any) -> None:
    """What each human's next acceleration answers (``AggressivenessTracker.update``):
    ``prev`` (3, H) its speed, closing speed (0 without a leader) and gap (1 m without one);
    ``prev_has`` whether it has a leader."""
    for h in range(speed.shape[0]):
        has = has_leader[h]
        prev_has[h] = has
        prev[0, h] = speed[h]
        prev[1, h] = closing[h] if has else 0.0
        prev[2, h] = gap[h] if has else 1.0

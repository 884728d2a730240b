"""The numpy implementation of the feature extraction, kept as the reference that the
compiled kernels (``rarl_safe/risk/kernels/features.py``) are tested against (tests only).

These are the package's functions as they were before the kernels (commit 57db210):
per-relation features, closest vehicle leader, the dense neighbourhood and the humans' IDM
posterior update with its bookkeeping of ids (:class:`ReferenceTracker`).
:class:`ReferenceExtractor` composes them like ``FeatureExtractor.extract``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.aggressiveness import EMERGENCY_DECEL_MPS2, AggressivenessTracker
from rarl_safe.risk.config import AggressivenessConfig, FeatureConfig
from rarl_safe.risk.features import N_FEATURES, FeatureExtractor, LeaderConstants
from rarl_safe.risk.neighbours import (
    AGGRESSIVE,
    DENSE_MAX,
    DENSITY,
    OCCLUDED,
    SPEED_VAR,
    sparse_neighbourhood,
)
from rarl_safe.risk.scene import CheckedScene, RiskScene, check_scene
from rarl_safe.risk.tracking import realign
from rarl_safe.shield.config import ShieldConfig

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

_LEAD_COLUMNS = np.array([0, 1, 2, 5])
_LEAD_SIGN = np.array([1.0, -1.0, 1.0, -1.0])


def speed_ext(scene: CheckedScene) -> FloatArray:
    ext = np.zeros(scene.n + 1)
    ext[:-1] = scene.speed_mps
    return ext


def relation_speeds(scene: CheckedScene, pairs: IntArray) -> FloatArray:
    return np.asarray(speed_ext(scene).take(pairs.T))


def leader_features(scene: CheckedScene, cfg: FeatureConfig, consts: LeaderConstants,
                    diff: FloatArray, speeds: FloatArray | None = None) -> FloatArray:
    pairs, gap = scene.pairs, scene.gap_m
    if not cfg.include_virtual_obstacles:
        keep = pairs[:, 1] >= 0
        pairs, gap, diff = pairs[keep], gap[keep], diff[keep]
        speeds = None if speeds is None else speeds[:, keep]
    out = np.empty((scene.n, 4))
    out[:] = consts.initial
    m = pairs.shape[0]
    if m:
        follower = pairs[:, 0]
        if speeds is None:
            speeds = relation_speeds(scene, pairs)
        v_f = speeds[0]
        rel = np.empty((m, 4))
        closing = np.maximum(diff, 0.0)
        floored = np.maximum(gap, cfg.min_gap_m)
        np.divide(closing, floored, out=rel[:, 0])
        np.divide(closing * closing, 2.0 * floored, out=rel[:, 2])
        rel[:, 1] = -cfg.time_headway_cap_s
        np.divide(-gap, v_f, out=rel[:, 1], where=v_f > 0.0)
        squares = speeds * speeds
        squares /= consts.two_brakes
        braking = squares[0] - squares[1]
        required = (consts.standstill_gap_m + consts.response_time_s * v_f
                    + np.maximum(braking, 0.0))
        np.subtract(required, gap, out=rel[:, 3])
        np.minimum(rel, consts.upper, out=rel)
        np.maximum(rel, consts.lower, out=rel)
        np.maximum.at(out, follower, rel)
    out *= _LEAD_SIGN
    return out


def closest_vehicle_leader(scene: CheckedScene, diff: FloatArray,
                           ) -> tuple[FloatArray, FloatArray, BoolArray]:
    pairs = scene.pairs
    veh = pairs[:, 1] >= 0
    follower, g, d = pairs[veh, 0], scene.gap_m[veh], diff[veh]
    gap = np.empty(scene.n)
    gap.fill(np.inf)
    np.minimum.at(gap, follower, g)
    has = gap < np.inf
    closing = np.zeros(scene.n)
    closest = g == gap[follower]
    closing[follower[closest]] = d[closest]
    return np.where(has, gap, 0.0), closing, has


def dense_neighbourhood(scene: CheckedScene, cfg: FeatureConfig, score: FloatArray,
                        out: FloatArray) -> None:
    n = scene.n
    if n == 0:
        return
    xy, speed = scene.xy_m, scene.speed_mps
    as_complex = np.ascontiguousarray(xy).view(np.complex128)
    delta = (as_complex - as_complex.T).view(np.float64).reshape(n, n, 2)
    dist = delta * delta
    dist = dist[:, :, 0] + dist[:, :, 1]
    np.sqrt(dist, out=dist)
    within = dist <= cfg.neighbourhood_radius_m
    near = within & ~np.eye(n, dtype=bool)
    group = within.astype(float)
    size = np.add.reduce(group, axis=0)
    count = size - 1.0
    window_km = 2.0 * cfg.neighbourhood_radius_m / 1000.0
    lane = scene.lane_index
    hot = np.asarray(lane[:, None] == np.arange(int(lane.max(initial=0)) + 1), dtype=float)
    lanes = np.add.reduce(group @ hot > 0.0, axis=1)
    np.divide(count / window_km, lanes, out=out[:, DENSITY])
    mean = group @ speed
    mean /= size
    var = group @ (speed * speed)
    var /= size
    var -= mean * mean
    np.maximum(var, 0.0, out=out[:, SPEED_VAR])
    unit = delta
    unit /= np.maximum(dist, 1e-9)[:, :, None]
    cosine = unit @ unit.transpose(0, 2, 1)
    cos_half = dist * dist
    cos_half += cfg.vehicle_half_width_m**2
    np.sqrt(cos_half, out=cos_half)
    np.divide(dist, cos_half, out=cos_half)
    covers = np.greater(cosine.transpose(2, 0, 1), cos_half.T[:, :, None])
    closest = np.minimum.reduce(np.where(covers, dist[:, :, None], np.inf), axis=0)
    hidden = closest < dist
    hidden |= dist > cfg.sensor_range_m
    hidden &= near
    np.divide(np.add.reduce(hidden, axis=1), np.maximum(count, 1.0), out=out[:, OCCLUDED])
    out[:, AGGRESSIVE] = np.maximum.reduce(np.where(near, score[:, None], 0.0), axis=0)


class ReferenceTracker(AggressivenessTracker):
    """The IDM posterior update in numpy, with its own state (the package's grid)."""

    def __init__(self, cfg: AggressivenessConfig) -> None:
        super().__init__(cfg)
        self._brake = 2.0 * np.sqrt(self.grid_max_accel_mps2 * cfg.comfortable_decel_mps2)
        self._log_post = np.zeros((0, self.grid_score.size))
        self._prev_speed_mps = np.zeros(0)
        self._prev_closing_mps = np.zeros(0)
        self._prev_gap_m = np.zeros(0)
        self._prev_has_leader = np.zeros(0, dtype=bool)

    @property
    def log_posterior(self) -> FloatArray:
        return self._log_post

    @property
    def previous_state(self) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
        return (self._prev_speed_mps, self._prev_closing_mps, self._prev_gap_m,
                self._prev_has_leader)

    def update(self, ids: Sequence[str], speed_mps: FloatArray, accel_mps2: FloatArray,
               closing_mps: FloatArray, gap_m: FloatArray, has_leader: BoolArray) -> FloatArray:
        ids = tuple(ids)
        size = self.grid_score.size
        if ids == self.ids:
            log_post, score = self._absorb(self._log_post, self._prev_speed_mps,
                                           self._prev_closing_mps, self._prev_gap_m,
                                           self._prev_has_leader, accel_mps2)
        else:
            kept_new, kept_old, fresh = realign(self.ids, ids)
            log_post = np.empty((len(ids), size))
            score = np.empty(len(ids))
            log_post[fresh] = self._log_uniform
            score[fresh] = self._prior_score
            if kept_new.size:
                log_post[kept_new], score[kept_new] = self._absorb(
                    self._log_post[kept_old], self._prev_speed_mps[kept_old],
                    self._prev_closing_mps[kept_old], self._prev_gap_m[kept_old],
                    self._prev_has_leader[kept_old], accel_mps2[kept_new])
        self.ids = ids
        self._log_post = log_post
        has = np.array(has_leader, dtype=bool)
        self._prev_speed_mps = np.array(speed_mps, dtype=float)
        self._prev_closing_mps = np.where(has, closing_mps, 0.0)
        self._prev_gap_m = np.where(has, gap_m, 1.0)
        self._prev_has_leader = has
        return score

    def predicted_accel_mps2(self, speed_mps: FloatArray, closing_mps: FloatArray,
                             gap_m: FloatArray, has_leader: BoolArray) -> FloatArray:
        v = speed_mps[:, None]
        ratio = v / self.grid_desired_speed_mps[None, :]
        ratio *= ratio
        ratio *= ratio
        free = np.subtract(1.0, ratio, out=ratio)
        term = v * self.grid_headway_s[None, :]
        term += (v * closing_mps[:, None]) / self._brake
        np.maximum(0.0, term, out=term)
        term += self.cfg.standstill_gap_m
        term /= np.maximum(gap_m, 0.1)[:, None]
        term *= term
        term *= has_leader[:, None]
        free -= term
        free *= self.grid_max_accel_mps2[None, :]
        return np.maximum(free, -EMERGENCY_DECEL_MPS2, out=free)

    def _absorb(self, log_prior: FloatArray, speed_mps: FloatArray, closing_mps: FloatArray,
                gap_m: FloatArray, has_leader: BoolArray, accel_mps2: FloatArray,
                ) -> tuple[FloatArray, FloatArray]:
        pred = self.predicted_accel_mps2(speed_mps, closing_mps, gap_m, has_leader)
        resid = np.subtract(accel_mps2[:, None], pred, out=pred)
        resid /= self.cfg.accel_noise_mps2
        resid *= resid
        resid *= 0.5
        updated = (1.0 - self.cfg.forgetting) * log_prior
        updated -= resid
        updated -= np.maximum.reduce(updated, axis=1, keepdims=True)
        unnormalised = np.exp(updated)
        total = np.add.reduce(unnormalised, axis=1)
        updated -= np.log(total)[:, None]
        score = unnormalised @ self.grid_score
        score /= total
        return updated, score


class ReferenceExtractor(FeatureExtractor):
    """``FeatureExtractor`` on the numpy reference functions."""

    def __init__(self, cfg: FeatureConfig | None = None,
                 aggressiveness: AggressivenessConfig | None = None,
                 shield_cfg: ShieldConfig | None = None) -> None:
        super().__init__(cfg, aggressiveness, shield_cfg)
        self.tracker = ReferenceTracker(aggressiveness or AggressivenessConfig())

    def extract(self, scene: RiskScene | CheckedScene) -> FloatArray:
        checked = scene if isinstance(scene, CheckedScene) else check_scene(scene)
        n = checked.n
        pairs = checked.pairs
        speeds = relation_speeds(checked, pairs)
        diff = speeds[0] - speeds[1]
        out = np.empty((n, N_FEATURES))
        out[:, _LEAD_COLUMNS] = leader_features(checked, self.cfg, self.leader_constants, diff,
                                                speeds)
        gap, closing, has_leader = closest_vehicle_leader(checked, diff)
        human_idx = np.flatnonzero(~checked.controlled)
        human_ids = tuple(checked.ids[i] for i in human_idx.tolist())
        score = np.zeros(n)
        score[human_idx] = self.tracker.update(
            human_ids, checked.speed_mps.take(human_idx), checked.accel_mps2.take(human_idx),
            closing.take(human_idx), gap.take(human_idx), has_leader.take(human_idx))
        if n <= DENSE_MAX:
            dense_neighbourhood(checked, self.cfg, score, out)
        else:
            sparse_neighbourhood(checked, self.cfg, score, out)
        return out

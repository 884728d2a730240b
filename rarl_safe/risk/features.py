"""Risk features per vehicle and step, vectorised over the scene (docs/risk.md, section 1).

Every feature is finite and bounded: a vehicle without a leader, with an opening gap or at
standstill gets the benign end of each range (no risk), never inf or NaN.

Speed: at the scene sizes of a rollout (tens of vehicles) the cost is the number of numpy
calls, so the per-relation features are computed on one stacked (M, 4) array (the minimum
features negated, so that one ``maximum.at`` reduces all four), per-config constants are
computed once, and the neighbourhood features share one distance matrix. Above
:data:`DENSE_MAX` vehicles the neighbours come from a sorted grid (``neighbours.py``,
O(N log N)) instead of the dense (N, N) matrices. ``tests/risk/test_fast_path.py`` checks the
result against the previous implementation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.aggressiveness import AggressivenessTracker
from rarl_safe.risk.config import AggressivenessConfig, FeatureConfig
from rarl_safe.risk.neighbours import DENSE_MAX, dense_neighbourhood, sparse_neighbourhood
from rarl_safe.risk.scene import CheckedScene, RiskScene, check_scene
from rarl_safe.shield.config import ShieldConfig

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

FEATURE_NAMES: tuple[str, ...] = (
    "inverse_ttc_per_s",
    "time_headway_s",
    "drac_mps2",
    "density_veh_per_km_lane",
    "neighbour_speed_var_m2ps2",
    "barrier_m",
    "occluded_share",
    "neighbour_aggressiveness",
)
N_FEATURES = len(FEATURE_NAMES)
_LEAD_COLUMNS = np.array([0, 1, 2, 5])
"""Columns of inverse TTC, headway, DRAC and barrier in :data:`FEATURE_NAMES`."""
_LEAD_SIGN = np.array([1.0, -1.0, 1.0, -1.0])
"""Headway and barrier are minima: reduced as maxima of their negatives."""

__all__ = ["DENSE_MAX", "FEATURE_NAMES", "N_FEATURES", "FeatureExtractor", "LeaderConstants"]


class LeaderConstants:
    """Per-config constants of the per-relation features (computed once)."""

    def __init__(self, cfg: FeatureConfig, shield_cfg: ShieldConfig) -> None:
        r_ref = cfg.barrier_reference_risk
        self.standstill_gap_m = float(shield_cfg.risk.standstill_gap(r_ref))
        self.response_time_s = float(shield_cfg.risk.response_time(r_ref))
        self.two_brake = 2.0 * shield_cfg.brake_mps2
        self.two_leader_brake = 2.0 * shield_cfg.leader_brake
        self.two_brakes = np.array([[self.two_brake], [self.two_leader_brake]])
        inf = np.inf
        hw_cap, b_cap = cfg.time_headway_cap_s, cfg.barrier_cap_m
        self.initial = np.array([0.0, -hw_cap, 0.0, -b_cap])
        self.upper = np.array([cfg.inverse_ttc_cap_per_s, inf, cfg.drac_cap_mps2, b_cap])
        self.lower = np.array([-inf, -hw_cap, -inf, -b_cap])


def relation_speeds(scene: CheckedScene, pairs: IntArray) -> FloatArray:
    """(2, M) the follower's and the leader's speed of each relation, in one gather (a leader
    -1 reads the trailing 0 of ``speed_ext``: a standing obstacle)."""
    return np.asarray(scene.speed_ext.take(pairs.T))


def leader_features(scene: CheckedScene, cfg: FeatureConfig, consts: LeaderConstants,
                    diff: FloatArray, speeds: FloatArray | None = None) -> FloatArray:
    """(N, 4): inverse TTC, time headway, DRAC and barrier, worst over each vehicle's leaders.

    Per relation with closing speed ``dv = v_f - v_l`` (``diff``, 0 for an obstacle's speed)
    and gap ``g`` (floored at ``min_gap_m``): ``1/TTC = max(dv, 0) / g``, ``THW = g / v_f``,
    ``DRAC = max(dv, 0)^2 / (2 g)``, ``h = barrier_m(g, v_f, v_l, r_ref)`` (the shield's
    barrier, with its risk-scheduled constants evaluated once). A vehicle takes the maximum
    inverse TTC and DRAC and the minimum headway and barrier over its relations. ``speeds``:
    (2, M) the follower's and the leader's speed per relation, when the caller has them.
    """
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
        closing = np.maximum(diff, 0.0)  # an opening gap is no collision course: 0, not < 0
        floored = np.maximum(gap, cfg.min_gap_m)
        np.divide(closing, floored, out=rel[:, 0])
        np.divide(closing * closing, 2.0 * floored, out=rel[:, 2])
        rel[:, 1] = -cfg.time_headway_cap_s  # at standstill: the cap
        np.divide(-gap, v_f, out=rel[:, 1], where=v_f > 0.0)
        squares = speeds * speeds  # v_f^2 / (2 b) - v_l^2 / (2 b_leader), both rows at once
        squares /= consts.two_brakes
        braking = squares[0] - squares[1]
        required = (consts.standstill_gap_m + consts.response_time_s * v_f
                    + np.maximum(braking, 0.0))
        np.subtract(required, gap, out=rel[:, 3])  # -barrier
        np.minimum(rel, consts.upper, out=rel)
        np.maximum(rel, consts.lower, out=rel)
        np.maximum.at(out, follower, rel)
    out *= _LEAD_SIGN
    return out


def closest_vehicle_leader(scene: CheckedScene, diff: FloatArray,
                           ) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Per vehicle: gap [m] and closing speed [m/s] to its closest vehicle leader, and whether
    it has one (stationary obstacles are not what a human's car-following reacts to)."""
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


class FeatureExtractor:
    """Computes :data:`FEATURE_NAMES` per vehicle; keeps the human drivers' IDM posteriors."""

    def __init__(self, cfg: FeatureConfig | None = None,
                 aggressiveness: AggressivenessConfig | None = None,
                 shield_cfg: ShieldConfig | None = None) -> None:
        self.cfg = cfg or FeatureConfig()
        self.shield_cfg = shield_cfg or ShieldConfig()
        self.tracker = AggressivenessTracker(aggressiveness or AggressivenessConfig())
        self.leader_constants = LeaderConstants(self.cfg, self.shield_cfg)
        self._humans_key: tuple[tuple[str, ...], bytes] = ((), b"")
        self._humans: tuple[IntArray, tuple[str, ...]] = (np.zeros(0, dtype=np.int64), ())

    def _human_rows(self, scene: CheckedScene) -> tuple[IntArray, tuple[str, ...]]:
        """Rows and ids of the human vehicles (cached while ids and flags are unchanged)."""
        key = (scene.ids, scene.controlled.tobytes())
        if key != self._humans_key:
            rows = np.flatnonzero(~scene.controlled)
            self._humans_key = key
            self._humans = (rows, tuple(scene.ids[i] for i in rows.tolist()))
        return self._humans

    def extract(self, scene: RiskScene | CheckedScene) -> FloatArray:
        """(N, F) features of this step, in the order of :data:`FEATURE_NAMES`.

        Updates the IDM posteriors of the human vehicles, so call it once per step.
        """
        checked = scene if isinstance(scene, CheckedScene) else check_scene(scene)
        n = checked.n
        pairs = checked.pairs
        speeds = relation_speeds(checked, pairs)
        diff = speeds[0] - speeds[1]
        out = np.empty((n, N_FEATURES))
        out[:, _LEAD_COLUMNS] = leader_features(checked, self.cfg, self.leader_constants, diff,
                                                speeds)
        gap, closing, has_leader = closest_vehicle_leader(checked, diff)
        human_idx, human_ids = self._human_rows(checked)
        score = np.zeros(n)
        score[human_idx] = self.tracker.update(
            human_ids, checked.speed_mps.take(human_idx), checked.accel_mps2.take(human_idx),
            closing.take(human_idx), gap.take(human_idx), has_leader.take(human_idx))
        if n <= DENSE_MAX:
            dense_neighbourhood(checked, self.cfg, score, out)
        else:
            sparse_neighbourhood(checked, self.cfg, score, out)
        return out

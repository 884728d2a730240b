"""Risk features per vehicle and step, vectorised over the scene (docs/risk.md, section 1).

Every feature is finite and bounded: a vehicle without a leader, with an opening gap or at
standstill gets the benign end of each range (no risk), never inf or NaN.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.config import AggressivenessConfig, FeatureConfig
from rarl_safe.shield.barrier import barrier_m
from rarl_safe.shield.config import ShieldConfig
from tests.risk.reference.aggressiveness import AggressivenessTracker
from tests.risk.reference.scene import CheckedScene, RiskScene, check_scene

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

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


def leader_features(scene: CheckedScene, cfg: FeatureConfig,
                    shield_cfg: ShieldConfig) -> FloatArray:
    """(N, 4): inverse TTC, time headway, DRAC and barrier, worst over each vehicle's leaders.

    Per relation with closing speed ``dv = v_f - v_l`` and gap ``g`` (floored at
    ``min_gap_m``): ``1/TTC = max(dv, 0) / g``, ``THW = g / v_f``, ``DRAC = max(dv, 0)^2 /
    (2 g)``, ``h = barrier_m(g, v_f, v_l, r_ref)``. A vehicle takes the maximum inverse TTC and
    DRAC and the minimum headway and barrier over its relations.
    """
    n = scene.n
    inv_ttc = np.zeros(n)
    headway = np.full(n, cfg.time_headway_cap_s)
    drac = np.zeros(n)
    barrier = np.full(n, cfg.barrier_cap_m)
    pairs, gap = scene.pairs, scene.gap_m
    if not cfg.include_virtual_obstacles:
        keep = pairs[:, 1] >= 0
        pairs, gap = pairs[keep], gap[keep]
    if pairs.shape[0] == 0:
        return np.stack([inv_ttc, headway, drac, barrier], axis=1)
    follower, leader = pairs[:, 0], pairs[:, 1]
    v_f = scene.speed_mps[follower]
    v_l = np.where(leader >= 0, scene.speed_mps[np.maximum(leader, 0)], 0.0)
    closing = np.maximum(v_f - v_l, 0.0)  # an opening gap is no collision course: 0, not < 0
    floored = np.maximum(gap, cfg.min_gap_m)
    moving = v_f > 0.0
    pair_headway = np.where(moving, gap / np.where(moving, v_f, 1.0), cfg.time_headway_cap_s)
    h = barrier_m(gap, v_f, v_l, cfg.barrier_reference_risk, shield_cfg)
    np.maximum.at(inv_ttc, follower, np.minimum(closing / floored, cfg.inverse_ttc_cap_per_s))
    np.minimum.at(headway, follower, np.minimum(pair_headway, cfg.time_headway_cap_s))
    np.maximum.at(drac, follower, np.minimum(closing**2 / (2.0 * floored), cfg.drac_cap_mps2))
    np.minimum.at(barrier, follower, np.clip(h, -cfg.barrier_cap_m, cfg.barrier_cap_m))
    return np.stack([inv_ttc, headway, drac, barrier], axis=1)


def neighbourhood(scene: CheckedScene, cfg: FeatureConfig) -> tuple[BoolArray, FloatArray]:
    """(N, N) mask of the other vehicles within the neighbourhood radius, and distances [m]."""
    delta = scene.xy_m[:, None, :] - scene.xy_m[None, :, :]
    dist = np.sqrt((delta**2).sum(axis=2))
    near = dist <= cfg.neighbourhood_radius_m
    np.fill_diagonal(near, False)
    return near, dist


def density_and_speed_var(scene: CheckedScene, near: BoolArray,
                          cfg: FeatureConfig) -> tuple[FloatArray, FloatArray]:
    """Local density [veh/km/lane] and the speed variance of the neighbourhood [m^2/s^2].

    Density counts the other vehicles within the radius, per km of the window ``2 R`` and per
    lane occupied in it (the distinct lane indices of the vehicle and its neighbours). The
    speed variance is over the vehicle and its neighbours (0 when alone).
    """
    n = scene.n
    count = near.sum(axis=1)
    lanes_hot = np.zeros((n, int(scene.lane_index.max(initial=0)) + 1), dtype=bool)
    lanes_hot[np.arange(n), scene.lane_index] = True
    lanes_seen = ((near.astype(np.int64) @ lanes_hot.astype(np.int64)) > 0) | lanes_hot
    lanes = lanes_seen.sum(axis=1)
    window_km = 2.0 * cfg.neighbourhood_radius_m / 1000.0
    density = count / window_km / lanes
    group = near.astype(float)
    np.fill_diagonal(group, 1.0)
    size = group.sum(axis=1)
    mean = group @ scene.speed_mps / size
    var = np.maximum(group @ scene.speed_mps**2 / size - mean**2, 0.0)
    return density, var


def occluded_share(scene: CheckedScene, near: BoolArray, dist: FloatArray,
                   cfg: FeatureConfig) -> FloatArray:
    """Share of a vehicle's neighbours it cannot perceive (0 without neighbours).

    A neighbour ``k`` is unobserved if it is beyond ``sensor_range_m`` or hidden: some other
    vehicle ``j`` closer to the observer covers its bearing, i.e. the bearings differ by less
    than ``atan(half_width / d_j)`` (occluders are discs of the configured half-width).
    """
    n = scene.n
    share = np.zeros(n)
    if n <= DENSE_OCCLUSION_MAX:
        return _occluded_share_dense(scene, near, dist, cfg)
    rows, cols = np.nonzero(near)
    if rows.size == 0:
        return share
    count = near.sum(axis=1)
    width = int(count.max())
    start = np.concatenate([[0], np.cumsum(count)[:-1]])
    slot = np.arange(rows.size) - start[rows]
    nb = np.zeros((n, width), dtype=np.int64)
    valid = np.zeros((n, width), dtype=bool)
    nb[rows, slot] = cols
    valid[rows, slot] = True
    d = np.where(valid, dist[np.arange(n)[:, None], nb], np.inf)
    delta = scene.xy_m[nb] - scene.xy_m[:, None, :]
    bearing = np.arctan2(delta[..., 1], delta[..., 0])
    half_angle = np.arctan2(cfg.vehicle_half_width_m, np.where(valid, d, 1.0))
    # sep[i, k, j]: bearing difference of neighbour k and candidate occluder j, wrapped to [0, pi]
    sep = np.abs((bearing[:, :, None] - bearing[:, None, :] + np.pi) % (2.0 * np.pi) - np.pi)
    hidden = (valid[:, None, :] & (d[:, None, :] < d[:, :, None])
              & (sep < half_angle[:, None, :])).any(axis=2)
    unobserved = valid & (hidden | (d > cfg.sensor_range_m))
    has = count > 0
    share[has] = unobserved.sum(axis=1)[has] / count[has]
    return share


DENSE_OCCLUSION_MAX = 48
"""Up to this many vehicles, occlusion is computed on dense (N, N, N) arrays (fewer numpy calls
than packing each vehicle's neighbours; the same result)."""


def _occluded_share_dense(scene: CheckedScene, near: BoolArray, dist: FloatArray,
                          cfg: FeatureConfig) -> FloatArray:
    """Dense form of :func:`occluded_share`: k is hidden from i by a closer j when the angle
    between the unit vectors i->k and i->j is below ``atan(w / d_ij)``, i.e. when their dot
    product exceeds ``cos atan(w / d_ij) = d_ij / sqrt(d_ij^2 + w^2)``."""
    delta = scene.xy_m[None, :, :] - scene.xy_m[:, None, :]  # [i, k]: from i to k
    unit = delta / np.maximum(dist, 1e-9)[:, :, None]
    cosine = unit @ unit.transpose(0, 2, 1)  # [i, k, j]
    cos_half = dist / np.sqrt(dist * dist + cfg.vehicle_half_width_m**2)
    hidden = (near[:, None, :] & (dist[:, None, :] < dist[:, :, None])
              & (cosine > cos_half[:, None, :])).any(axis=2)
    unobserved = near & (hidden | (dist > cfg.sensor_range_m))
    return np.asarray(unobserved.sum(axis=1) / np.maximum(near.sum(axis=1), 1))


def closest_vehicle_leader(scene: CheckedScene) -> tuple[FloatArray, FloatArray, BoolArray]:
    """Per vehicle: gap [m] and closing speed [m/s] to its closest vehicle leader, and whether
    it has one (stationary obstacles are not what a human's car-following reacts to)."""
    n = scene.n
    gap = np.full(n, np.inf)
    pairs = scene.pairs
    veh = pairs[:, 1] >= 0
    np.minimum.at(gap, pairs[veh, 0], scene.gap_m[veh])
    has = np.isfinite(gap)
    closing = np.zeros(n)
    if veh.any():
        follower, leader, g = pairs[veh, 0], pairs[veh, 1], scene.gap_m[veh]
        closest = g == gap[follower]
        closing[follower[closest]] = (scene.speed_mps[follower[closest]]
                                      - scene.speed_mps[leader[closest]])
    return np.where(has, gap, 0.0), closing, has


class FeatureExtractor:
    """Computes :data:`FEATURE_NAMES` per vehicle; keeps the human drivers' IDM posteriors."""

    def __init__(self, cfg: FeatureConfig | None = None,
                 aggressiveness: AggressivenessConfig | None = None,
                 shield_cfg: ShieldConfig | None = None) -> None:
        self.cfg = cfg or FeatureConfig()
        self.shield_cfg = shield_cfg or ShieldConfig()
        self.tracker = AggressivenessTracker(aggressiveness or AggressivenessConfig())

    def extract(self, scene: RiskScene | CheckedScene) -> FloatArray:
        """(N, F) features of this step, in the order of :data:`FEATURE_NAMES`.

        Updates the IDM posteriors of the human vehicles, so call it once per step.
        """
        checked = scene if isinstance(scene, CheckedScene) else check_scene(scene)
        n = checked.n
        lead = leader_features(checked, self.cfg, self.shield_cfg)
        near, dist = neighbourhood(checked, self.cfg)
        density, speed_var = density_and_speed_var(checked, near, self.cfg)
        hidden = occluded_share(checked, near, dist, self.cfg)
        human = ~checked.controlled
        gap, closing, has_leader = closest_vehicle_leader(checked)
        score = np.zeros(n)
        human_idx = np.flatnonzero(human)
        score[human_idx] = self.tracker.update(
            [checked.ids[i] for i in human_idx], checked.speed_mps[human_idx],
            checked.accel_mps2[human_idx], closing[human_idx], gap[human_idx],
            has_leader[human_idx])
        aggressive = np.where(near & human[None, :], score[None, :], 0.0).max(axis=1, initial=0.0)
        return np.stack([lead[:, 0], lead[:, 1], lead[:, 2], density, speed_var, lead[:, 3],
                         hidden, aggressive], axis=1)

"""Risk features per vehicle and step, vectorised over the scene (docs/risk.md, section 1).

Every feature is finite and bounded: a vehicle without a leader, with an opening gap or at
standstill gets the benign end of each range (no risk), never inf or NaN.

Speed: at the scene sizes of a rollout (tens of vehicles) the cost was the number of calls,
so one compiled call per step does the per-relation features, the closest vehicle leaders,
the IDM posterior update and the dense neighbourhood (``kernels.features.extract_kernel``;
the numpy implementation is kept in ``tests/risk/reference_features.py`` and the kernels are
tested against it). Above :data:`DENSE_MAX` vehicles the neighbours come from a sorted grid
(``neighbours.py``, O(N log N)) instead of the dense (N, N) distances.
``tests/risk/test_fast_path.py`` checks the result against recorded outputs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.aggressiveness import AggressivenessTracker
from rarl_safe.risk.config import AggressivenessConfig, FeatureConfig
from rarl_safe.risk.kernels.features import DENSE_MAX, extract_kernel, pack_features
from rarl_safe.risk.kernels.idm import SCORE, STATE_EXTRA
from rarl_safe.risk.neighbours import sparse_neighbourhood
from rarl_safe.risk.scene import CheckedScene, RiskScene, check_scene
from rarl_safe.shield.config import ShieldConfig

FloatArray = NDArray[np.float64]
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

__all__ = ["DENSE_MAX", "FEATURE_NAMES", "N_FEATURES", "FeatureExtractor", "LeaderConstants"]


class LeaderConstants:
    """Per-config constants of the per-relation features (computed once).

    Per relation with closing speed ``dv = v_f - v_l`` (0 for an obstacle's speed) and gap
    ``g`` (floored at ``min_gap_m``): ``1/TTC = max(dv, 0) / g``, ``THW = g / v_f`` (the cap at
    standstill), ``DRAC = max(dv, 0)^2 / (2 g)``, ``h = barrier_m(g, v_f, v_l, r_ref)`` (the
    shield's barrier, with its risk-scheduled constants evaluated here once). A vehicle takes
    the maximum inverse TTC and DRAC and the minimum headway and barrier over its relations.
    """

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
        """Start and clip bounds of the per-relation (inverse TTC, -headway, DRAC, -barrier):
        headway and barrier are minima, reduced as maxima of their negatives."""


class FeatureExtractor:
    """Computes :data:`FEATURE_NAMES` per vehicle; keeps the human drivers' IDM posteriors."""

    def __init__(self, cfg: FeatureConfig | None = None,
                 aggressiveness: AggressivenessConfig | None = None,
                 shield_cfg: ShieldConfig | None = None) -> None:
        self.cfg = cfg or FeatureConfig()
        self.shield_cfg = shield_cfg or ShieldConfig()
        self.tracker = AggressivenessTracker(aggressiveness or AggressivenessConfig())
        self.leader_constants = c = LeaderConstants(self.cfg, self.shield_cfg)
        f = self.cfg
        self._consts = pack_features(
            f.include_virtual_obstacles, f.min_gap_m, c.standstill_gap_m, c.response_time_s,
            c.two_brake, c.two_leader_brake, c.initial, c.upper, c.lower,
            f.neighbourhood_radius_m, f.vehicle_half_width_m, f.sensor_range_m)
        # the humans of the last scene (ids and controlled flags as the key), their rows and
        # ids, and the kernel's (2, H) rows / tracker rows when the tracker holds those ids
        self._humans_key: tuple[tuple[str, ...], bytes] = ((), b"")
        self._human_rows: IntArray = np.zeros(0, dtype=np.int64)
        self._human_ids: tuple[str, ...] = ()
        self._same_humans = np.zeros((2, 0), dtype=np.int64)

    def _humans(self, scene: CheckedScene) -> IntArray:
        """(2, H): the scene rows of the human vehicles and their rows in the tracker's state
        (-1: new); realigned only when the ids or flags change."""
        ids, flags = scene.ids, scene.controlled.tobytes()
        key_ids, key_flags = self._humans_key
        if not ((ids is key_ids or ids == key_ids) and flags == key_flags):
            rows = np.flatnonzero(~scene.controlled)
            self._humans_key = (ids, flags)
            self._human_rows = rows
            self._human_ids = tuple(ids[i] for i in rows.tolist())
            self._same_humans = np.stack([rows, np.arange(rows.size)])
        if self.tracker.ids is self._human_ids:  # the humans of the last step, in its order
            return self._same_humans
        return np.stack([self._human_rows, self.tracker.source_rows(self._human_ids)])

    def extract(self, scene: RiskScene | CheckedScene) -> FloatArray:
        """(N, F) features of this step, in the order of :data:`FEATURE_NAMES`.

        Updates the IDM posteriors of the human vehicles, so call it once per step. The
        returned array is new each step.
        """
        checked = scene if isinstance(scene, CheckedScene) else check_scene(scene)
        humans = self._humans(checked)
        tracker = self.tracker
        out = np.empty((checked.n, N_FEATURES))
        state = tracker.new_state(humans.shape[1])
        extract_kernel(checked.speed_mps, checked.accel_mps2, checked.xy_m, checked.lane_index,
                       checked.pairs, checked.gap_m, humans, tracker.state, self._consts,
                       tracker.constants, out, state)
        tracker.commit(self._human_ids, state)
        if checked.n > DENSE_MAX:
            score = np.zeros(checked.n)
            score[self._human_rows] = state[:, SCORE - STATE_EXTRA]  # this step's scores
            sparse_neighbourhood(checked, self.cfg, score, out)
        return out

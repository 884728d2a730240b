"""Risk features per vehicle and step, vectorised over the scene (docs/risk.md, section 1).

Every feature is finite and bounded: a vehicle without a leader, with an opening gap or at
standstill gets the benign end of each range (no risk), never inf or NaN.

Speed: at the scene sizes of a rollout (tens of vehicles) numpy's cost was the number of
calls, so the per-relation features, the closest vehicle leaders, the IDM posterior update and
the dense neighbourhood run as compiled loops (``_kernels_features.py``; the numpy
implementation is kept in ``tests/risk/reference_features.py`` and the kernels are tested
equal to it, bit for bit). Above :data:`DENSE_MAX` vehicles the neighbours come from a sorted
grid (``neighbours.py``, O(N log N)) instead of the dense (N, N) matrices.
``tests/risk/test_fast_path.py`` checks the result against recorded outputs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk._kernels_features import relation_kernel
from rarl_safe.risk.aggressiveness import AggressivenessTracker
from rarl_safe.risk.config import AggressivenessConfig, FeatureConfig
from rarl_safe.risk.neighbours import DENSE_MAX, dense_neighbourhood, sparse_neighbourhood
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
        out = np.empty((n, N_FEATURES))
        gap, closing, has_leader = np.empty(n), np.empty(n), np.empty(n, dtype=np.bool_)
        c, cfg = self.leader_constants, self.cfg
        relation_kernel(checked.pairs, checked.gap_m, checked.speed_mps,
                        cfg.include_virtual_obstacles, cfg.min_gap_m, c.standstill_gap_m,
                        c.response_time_s, c.two_brake, c.two_leader_brake, c.initial, c.upper,
                        c.lower, out, gap, closing, has_leader)
        human_idx, human_ids = self._human_rows(checked)
        score = np.zeros(n)
        score[human_idx] = self.tracker.update(
            human_ids, checked.speed_mps.take(human_idx), checked.accel_mps2.take(human_idx),
            closing.take(human_idx), gap.take(human_idx), has_leader.take(human_idx))
        if n <= DENSE_MAX:
            dense_neighbourhood(checked, cfg, score, out)
        else:
            sparse_neighbourhood(checked, cfg, score, out)
        return out

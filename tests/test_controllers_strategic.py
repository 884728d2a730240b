"""The ``idm`` controller's strategic lane changes keep a safe gap on the target lane."""

from __future__ import annotations

import numpy as np

from rarl_safe.controllers.python_models import _unsafe_sides
from scenarios.sumo.scene import Scene


def _scene(follower_gap_m: float, follower_mps: float, leader_gap_m: float) -> Scene:
    """Ego (0) at 10 m/s; on its left lane a follower (1) and a leader (2)."""
    n = 3
    return Scene(time_s=0.0, ids=["ego", "f", "l"],
                 speed_mps=np.array([10.0, follower_mps, 10.0]), accel_mps2=np.zeros(n),
                 lane_ids=["e_0", "e_1", "e_1"], lane_index=np.array([0, 1, 1]),
                 lane_pos_m=np.zeros(n), length_m=np.full(n, 5.0), xy_m=np.zeros((n, 2)),
                 controlled=np.array([True, False, False]),
                 pairs=np.zeros((0, 2), np.int64), gap_m=np.zeros(0),
                 pair_kind=np.zeros(0, np.int8), lat_pairs=np.array([[0, 1], [0, 2]]),
                 lat_side=np.array([1, 1], np.int8), lat_role=np.array([-1, 1], np.int8),
                 lat_gap_m=np.array([follower_gap_m, leader_gap_m]),
                 conflicts=np.zeros((0, 2), np.int64), conflict_ego_dist_m=np.zeros(0),
                 conflict_foe_dist_m=np.zeros(0), conflict_ego_yields=np.zeros(0, bool))


def test_a_fast_close_follower_or_a_close_leader_makes_the_side_unsafe() -> None:
    # follower at 15 m/s needs 2 + 15 + 5**2 / 8 = 20.1 m; the leader 2 + 0.5 * 10 = 7 m
    assert _unsafe_sides(_scene(30.0, 15.0, 20.0)) == set()
    assert _unsafe_sides(_scene(19.0, 15.0, 20.0)) == {(0, 1)}
    assert _unsafe_sides(_scene(30.0, 15.0, 6.0)) == {(0, 1)}
    assert _unsafe_sides(_scene(13.0, 10.0, 20.0)) == set()  # same speed: 2 + 10 = 12 m

"""The reference MOBIL lane-change decision on hand-made scenes (no SUMO)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from scenarios.sumo.reference import mobil_lane_change
from scenarios.sumo.scene import Scene


def _scene(n_lanes: int, left_follower_gap: float | None, left_follower_v: float = 20.0,
           ) -> Scene:
    """Controlled ego at 20 m/s on lane 0, 12 m behind a 5 m/s leader; optionally a follower
    on the left lane."""
    ids = ["ego", "lead"] + (["lf"] if left_follower_gap is not None else [])
    n = len(ids)
    lat = ([[0, 2]], [1], [-1], [left_follower_gap]) if left_follower_gap is not None else (
        np.zeros((0, 2)), [], [], [])
    sc = Scene(time_s=0.0, ids=ids,
               speed_mps=np.array([20.0, 5.0, left_follower_v][:n]), accel_mps2=np.zeros(n),
               lane_ids=["e_0", "e_0", "e_1"][:n], lane_index=np.array([0, 0, 1][:n]),
               lane_pos_m=np.zeros(n), length_m=np.full(n, 5.0), xy_m=np.zeros((n, 2)),
               controlled=np.array([True, False, False][:n]),
               pairs=np.array([[0, 1]]), gap_m=np.array([12.0]),
               pair_kind=np.zeros(1, dtype=np.int8),
               lat_pairs=np.array(lat[0], dtype=np.int64).reshape(-1, 2),
               lat_side=np.array(lat[1], dtype=np.int8), lat_role=np.array(lat[2], dtype=np.int8),
               lat_gap_m=np.array(lat[3], dtype=float), conflicts=np.zeros((0, 2), dtype=np.int64),
               conflict_ego_dist_m=np.zeros(0), conflict_foe_dist_m=np.zeros(0),
               conflict_ego_yields=np.zeros(0, dtype=bool))
    sc.__dict__["_lane_table"] = SimpleNamespace(n_lanes=np.array([n_lanes]),
                                                 internal=np.array([False]))
    sc.__dict__["_lane_codes"] = np.zeros(n, dtype=np.int64)
    return sc


def test_mobil_changes_to_a_free_left_lane_only_when_safe() -> None:
    assert mobil_lane_change(_scene(2, None)).tolist() == [1, 0]  # slow leader, free left lane
    assert mobil_lane_change(_scene(1, None)).tolist() == [0, 0]  # no lane on either side
    assert mobil_lane_change(_scene(2, 40.0)).tolist() == [1, 0, 0]  # follower far back
    # a fast follower close behind on the left would brake harder than b_safe: keep the lane
    assert mobil_lane_change(_scene(2, 4.0, left_follower_v=30.0)).tolist() == [0, 0, 0]
    # seeded dice: the same seed gives the same commands, acted on some of the steps only
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(7)
        runs.append([int(mobil_lane_change(_scene(2, None), rng=rng)[0]) for _ in range(20)])
    assert runs[0] == runs[1] and set(runs[0]) == {0, 1}

"""Closed-form feature values on hand-made scenes, edge cases and input errors."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.risk import FEATURE_NAMES, FeatureConfig, FeatureExtractor, RiskScene
from rarl_safe.risk.scene import check_scene
from rarl_safe.shield.barrier import barrier_m
from rarl_safe.shield.config import ShieldConfig
from tests.risk.helpers import ToyScene, column


def features_of(scene: ToyScene, cfg: FeatureConfig | None = None) -> np.ndarray:
    return FeatureExtractor(cfg).extract(scene)


def two_car(follower_mps: float, leader_mps: float, gap_m: float) -> ToyScene:
    return ToyScene(ids=["f", "l"], speed_mps=np.array([follower_mps, leader_mps]),
                    xy_m=np.array([[0.0, 0.0], [gap_m + 5.0, 0.0]]),
                    pairs=np.array([[0, 1]]), gap_m=np.array([gap_m]))


def test_leader_features_closed_form() -> None:
    x = features_of(two_car(20.0, 15.0, 25.0))
    assert x.shape == (2, len(FEATURE_NAMES))
    assert x[0, column("inverse_ttc_per_s")] == pytest.approx(5.0 / 25.0)
    assert x[0, column("time_headway_s")] == pytest.approx(25.0 / 20.0)
    assert x[0, column("drac_mps2")] == pytest.approx(25.0 / 50.0)
    # d_safe = d0 + tau v + v^2/(2 B_F) - u^2/(2 B_L) = 2 + 10 + 400/12 - 225/16 at risk 0
    assert x[0, column("barrier_m")] == pytest.approx(25.0 - (12.0 + 400.0 / 12.0 - 225.0 / 16.0))
    expected = barrier_m(25.0, 20.0, 15.0, 0.0, ShieldConfig())
    assert x[0, column("barrier_m")] == pytest.approx(float(expected))
    cfg = FeatureConfig()  # the leader has no leader: benign end of every range
    assert x[1, column("inverse_ttc_per_s")] == 0.0
    assert x[1, column("time_headway_s")] == cfg.time_headway_cap_s
    assert x[1, column("drac_mps2")] == 0.0
    assert x[1, column("barrier_m")] == cfg.barrier_cap_m


def test_opening_gap_is_no_risk_and_zero_gap_stays_finite() -> None:
    opening = features_of(two_car(15.0, 20.0, 10.0))
    assert opening[0, column("inverse_ttc_per_s")] == 0.0
    assert opening[0, column("drac_mps2")] == 0.0
    touching = features_of(two_car(20.0, 0.0, 0.0))
    cfg = FeatureConfig()
    assert np.isfinite(touching).all()
    assert touching[0, column("inverse_ttc_per_s")] == cfg.inverse_ttc_cap_per_s
    assert touching[0, column("drac_mps2")] == cfg.drac_cap_mps2
    assert touching[0, column("time_headway_s")] == 0.0
    stopped = features_of(two_car(0.0, 0.0, 3.0))
    assert stopped[0, column("time_headway_s")] == cfg.time_headway_cap_s


def test_worst_relation_wins_and_obstacles_count() -> None:
    scene = ToyScene(ids=["f", "l"], speed_mps=np.array([10.0, 10.0]),
                     xy_m=np.array([[0.0, 0.0], [40.0, 0.0]]),
                     pairs=np.array([[0, 1], [0, -1]]), gap_m=np.array([35.0, 20.0]))
    x = features_of(scene)
    assert x[0, column("inverse_ttc_per_s")] == pytest.approx(10.0 / 20.0)  # the stop line
    assert x[0, column("time_headway_s")] == pytest.approx(2.0)
    without = features_of(scene, FeatureConfig(include_virtual_obstacles=False))
    assert without[0, column("inverse_ttc_per_s")] == 0.0
    assert without[0, column("time_headway_s")] == pytest.approx(3.5)


def test_density_and_speed_variance() -> None:
    scene = ToyScene(ids=["a", "b", "c", "far"], speed_mps=np.array([10.0, 20.0, 30.0, 5.0]),
                     xy_m=np.array([[0.0, 0.0], [50.0, 0.0], [90.0, 3.5], [500.0, 0.0]]),
                     lane_index=np.array([0, 0, 1, 0]))
    x = features_of(scene)
    # b sees a and c within 100 m on two lanes: 2 vehicles / 0.2 km / 2 lanes
    assert x[1, column("density_veh_per_km_lane")] == pytest.approx(5.0)
    assert x[1, column("neighbour_speed_var_m2ps2")] == pytest.approx(np.var([10.0, 20.0, 30.0]))
    # a sees b only (c is 90.07 m away: inside), lanes 0 and 1
    assert x[0, column("density_veh_per_km_lane")] == pytest.approx(2 / 0.2 / 2)
    assert x[3, column("density_veh_per_km_lane")] == 0.0
    assert x[3, column("neighbour_speed_var_m2ps2")] == 0.0


def test_occluded_share() -> None:
    scene = ToyScene(ids=["ego", "near", "behind", "side", "far"],
                     speed_mps=np.full(5, 10.0),
                     xy_m=np.array([[0.0, 0.0], [10.0, 0.0], [30.0, 0.5], [0.0, 50.0],
                                    [0.0, -90.0]]))
    x = features_of(scene)
    # 'behind' is 0.95 deg off the axis, inside the 5.1 deg half-angle of 'near'; 'far' is
    # beyond the 80 m sensor range: 2 of the ego's 4 neighbours are unobserved.
    assert x[0, column("occluded_share")] == pytest.approx(0.5)
    lone = features_of(ToyScene(ids=["x"], speed_mps=np.array([5.0]), xy_m=np.zeros((1, 2))))
    assert lone[0, column("occluded_share")] == 0.0


def test_neighbour_aggressiveness_only_counts_humans() -> None:
    scene = ToyScene(ids=["av", "human"], speed_mps=np.array([10.0, 10.0]),
                     xy_m=np.array([[0.0, 0.0], [20.0, 0.0]]),
                     controlled=np.array([True, False]))
    extractor = FeatureExtractor()
    x = extractor.extract(scene)
    prior_mean = extractor.tracker.grid_score.mean()  # a new driver: the uniform prior's mean
    assert x[0, column("neighbour_aggressiveness")] == pytest.approx(prior_mean)
    assert x[1, column("neighbour_aggressiveness")] == 0.0  # its only neighbour is an AV


def test_sumo_scene_satisfies_the_protocol() -> None:
    sumo_scene = pytest.importorskip("scenarios.sumo.scene")
    scene = sumo_scene.Scene(
        time_s=0.0, ids=["a", "b"], speed_mps=np.array([12.0, 10.0]),
        accel_mps2=np.zeros(2), lane_ids=["e_0", "e_0"], lane_index=np.array([0, 0]),
        lane_pos_m=np.array([10.0, 40.0]), length_m=np.array([5.0, 5.0]),
        xy_m=np.array([[10.0, 0.0], [40.0, 0.0]]), controlled=np.array([True, False]),
        pairs=np.array([[0, 1]]), gap_m=np.array([25.0]), pair_kind=np.zeros(1, np.int8),
        lat_pairs=np.zeros((0, 2), np.int64), lat_side=np.zeros(0, np.int8),
        lat_role=np.zeros(0, np.int8), lat_gap_m=np.zeros(0),
        conflicts=np.zeros((0, 2), np.int64), conflict_ego_dist_m=np.zeros(0),
        conflict_foe_dist_m=np.zeros(0), conflict_ego_yields=np.zeros(0, bool))
    assert isinstance(scene, RiskScene)
    x = FeatureExtractor().extract(scene)
    assert x[0, column("inverse_ttc_per_s")] == pytest.approx(2.0 / 25.0)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"speed_mps": np.array([1.0, np.nan])}, r"scene.speed_mps\[1\] = nan \(vehicle 'l'\)"),
        ({"speed_mps": np.array([1.0, -2.0])}, r"scene.speed_mps\[1\] = -2.0"),
        ({"xy_m": np.zeros((2, 3))}, r"scene.xy_m must have shape \(2, 2\)"),
        ({"accel_mps2": np.array([np.inf, 0.0])}, r"scene.accel_mps2\[0\] = inf"),
        ({"gap_m": np.array([np.nan])}, r"scene.gap_m\[0\] = nan"),
        ({"gap_m": np.array([1.0, 2.0])}, r"scene.gap_m must have shape \(1,\)"),
        ({"pairs": np.array([[0, 5]])}, r"scene.pairs\[0\] = \[0, 5\] is out of range"),
        ({"ids": ["f", "f"]}, r"scene.ids\[1\] = 'f' repeats scene.ids\[0\]"),
    ],
)
def test_bad_input_names_field_and_index(change: dict[str, object], message: str) -> None:
    scene = two_car(20.0, 15.0, 25.0)
    for key, value in change.items():
        setattr(scene, key, value)
    with pytest.raises(ValueError, match=message):
        check_scene(scene)


def test_empty_scene() -> None:
    x = features_of(ToyScene(ids=[], speed_mps=np.zeros(0), xy_m=np.zeros((0, 2))))
    assert x.shape == (0, len(FEATURE_NAMES))

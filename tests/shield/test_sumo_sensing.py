"""The SUMO loop's sensing model (rarl_safe.shielded_sumo.sensing), without SUMO: delayed
readings are those of the right step, errors stay within their bounds and are seeded."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from rarl_safe.commands.shield import _sensing
from rarl_safe.shield import Scene
from rarl_safe.shield.config import SensingBounds
from rarl_safe.shielded_sumo.sensing import SensingModel, SensingNoise
from scenarios.sumo.scene import Scene as BridgeScene


def _scene(t: int, with_new: bool = False) -> Scene:
    """Human leader 'h', controlled 'a' behind it, controlled 'b' behind 'a'; speeds and gaps
    encode the step so a delayed reading shows its age."""
    names = ["h", "a", "b"] + (["new"] if with_new else [])
    speed = [10.0 + t, 20.0 + t, 30.0 + t] + ([5.0 + t] if with_new else [])
    ctrl = [False, True, True] + ([True] if with_new else [])
    pairs = [[1, 0], [2, 1], [1, -1]] + ([[3, -1]] if with_new else [])
    gaps = [100.0 + t, 200.0 + t, 300.0 + t] + ([400.0 + t] if with_new else [])
    return Scene(speed, ctrl, pairs, gaps, names)


def test_no_noise_is_the_scene_itself() -> None:
    model = SensingModel(SensingNoise(), 0.1, np.random.default_rng(0))
    sensed = model.sense(_scene(0))
    assert sensed.scene.speed_mps.tolist() == [10.0, 20.0, 30.0]
    assert sensed.scene.gap_m.tolist() == [100.0, 300.0, 200.0]  # grouped by leader kind
    assert sensed.gap_age_steps.tolist() == [0, 0, 0]


def test_delays_read_the_right_step() -> None:
    model = SensingModel(SensingNoise(delay_s=0.1, human_delay_s=0.3), 0.1,
                         np.random.default_rng(0))
    for t in range(5):
        sensed = model.sense(_scene(t, with_new=t >= 3))
    got = dict(zip(map(tuple, sensed.scene.pairs.tolist()), sensed.scene.gap_m.tolist(),
                   strict=True))
    ages = dict(zip(map(tuple, sensed.scene.pairs.tolist()), sensed.gap_age_steps.tolist(),
                    strict=True))
    assert got[(1, 0)] == 100.0 + 4 - 3 and ages[(1, 0)] == 3  # human leader: radar delay
    assert got[(1, -1)] == 300.0 + 4 - 3 and ages[(1, -1)] == 3  # obstacle: radar delay
    assert got[(2, 1)] == 200.0 + 4 - 1 and ages[(2, 1)] == 1  # controlled leader: V2V
    assert got[(3, -1)] == 400.0 + 4 - 1 and ages[(3, -1)] == 1  # seen since step 3 only
    assert sensed.scene.speed_mps[1] == 20.0 + 4 - 1  # own speed over V2V
    assert sensed.scene.speed_mps[0] == 10.0 + 4 - 3  # a human's speed over radar
    assert sensed.leader_speed_mps[list(got).index((1, 0))] == 10.0 + 4 - 3


def test_errors_are_bounded_and_seeded() -> None:
    noise = SensingNoise(gap_error_m=0.4, speed_error_mps=0.12)

    def draw(seed: int) -> np.ndarray:
        model = SensingModel(noise, 0.1, np.random.default_rng(seed))
        out = [model.sense(_scene(0)) for _ in range(200)]
        return np.array([np.concatenate([s.scene.gap_m, s.scene.speed_mps]) for s in out])

    first, again, other = draw(1), draw(1), draw(2)
    truth = np.array([100.0, 300.0, 200.0, 10.0, 20.0, 30.0])
    err = first - truth
    assert np.all(np.abs(err[:, :3]) <= 0.4) and np.all(np.abs(err[:, 3:]) <= 0.12)
    assert np.abs(err[:, :3]).max() > 0.3  # the errors reach near their bound
    assert np.array_equal(first, again) and not np.array_equal(first, other)


def test_policy_view_is_perturbed_within_bounds() -> None:
    n = 2
    scene = BridgeScene(
        time_s=0.0, ids=["a", "b"], speed_mps=np.array([10.0, 0.05]),
        accel_mps2=np.zeros(n), lane_ids=["e_0", "e_0"], lane_index=np.zeros(n, np.int64),
        lane_pos_m=np.array([50.0, 10.0]), length_m=np.full(n, 5.0), xy_m=np.zeros((n, 2)),
        controlled=np.array([True, False]), pairs=np.array([[0, 1]]), gap_m=np.array([35.0]),
        pair_kind=np.zeros(1, np.int8), lat_pairs=np.zeros((0, 2), np.int64),
        lat_side=np.zeros(0, np.int8), lat_role=np.zeros(0, np.int8), lat_gap_m=np.zeros(0),
        conflicts=np.zeros((0, 2), np.int64), conflict_ego_dist_m=np.zeros(0),
        conflict_foe_dist_m=np.zeros(0), conflict_ego_yields=np.zeros(0, bool))
    model = SensingModel(SensingNoise(gap_error_m=1.0, speed_error_mps=0.5, accel_error_mps2=0.3),
                         0.1, np.random.default_rng(3))
    view = model.policy_view(scene)
    assert abs(view.gap_m[0] - 35.0) <= 1.0 and view.gap_m[0] != 35.0
    assert np.all(view.speed_mps >= 0.0) and abs(view.speed_mps[0] - 10.0) <= 0.5
    assert np.all(np.abs(view.accel_mps2) <= 0.3)
    assert scene.gap_m[0] == 35.0  # the scene itself is untouched


def test_noise_is_validated() -> None:
    with pytest.raises(ValueError, match="gap_error_m"):
        SensingNoise(gap_error_m=-1.0)
    with pytest.raises(ValueError, match="delay_s"):
        SensingNoise(delay_s=float("nan"))


def test_command_options_build_the_sensing() -> None:
    base = {"sensing_delay_s": 0.0, "sensing_human_delay_s": 0.5, "sensing_gap_error_m": 1.0,
            "sensing_speed_error_mps": 0.0, "sensing_accel_error_mps2": 0.2,
            "sensing_at_bounds": False, "ignore_sensing": False}
    noise, bounds = _sensing(argparse.Namespace(**base))
    assert noise == SensingNoise(0.0, 0.5, 1.0, 0.0, 0.2) and bounds is None
    noise, bounds = _sensing(argparse.Namespace(**{**base, "sensing_at_bounds": True,
                                                   "ignore_sensing": True}))
    b = SensingBounds()
    assert (noise.delay_s, noise.human_delay_s, noise.gap_error_m, noise.speed_error_mps) == (
        b.max_delay_s, b.human_max_delay_s, b.gap_error_m, b.speed_error_mps)
    assert bounds == SensingBounds(compensate=False)

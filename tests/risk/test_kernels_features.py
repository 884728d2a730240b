"""The compiled feature kernels agree with the numpy reference (``reference_features.py``) to
a relative 1e-12 (the posterior score's sum is a plain loop, the reference's a BLAS product):
random scene sequences with vehicles entering and leaving, missing leaders, obstacles,
standstill and opening gaps (infinite TTC), N from 0 to DENSE_MAX and beyond; the decisions at
exact ties (equal gaps, vehicles on one spot, neighbours exactly at the radius and at the
sensor range, equal bearings, the occlusion boundary) and the IDM predictions exactly."""

from __future__ import annotations

import itertools
from dataclasses import FrozenInstanceError, fields, replace

import numpy as np
import pytest

from rarl_safe.risk import FeatureConfig, FeatureExtractor
from rarl_safe.risk.aggressiveness import AggressivenessTracker
from rarl_safe.risk.config import AggressivenessConfig
from rarl_safe.risk.kernels.idm import LOG_MIN_NORMAL
from rarl_safe.risk.neighbours import DENSE_MAX
from rarl_safe.risk.scene import CheckedScene, _check_fields, check_scene
from tests.risk.helpers import ToyScene
from tests.risk.reference_features import ReferenceExtractor, ReferenceTracker
from tests.risk.test_fast_path import scene_sequence


def random_scene(rng: np.random.Generator, ids: list[str], layout: str) -> ToyScene:
    """One step: positions by ``layout``, leaders per lane (some dropped: missing leaders),
    obstacles, standing vehicles, equal and zero gaps, humans and AVs."""
    n = len(ids)
    lane = rng.integers(0, 3, n)
    if layout == "grid":  # lanes 3.5 m apart, slots 20 m apart: 80 m and 100 m occur
        xy = np.stack([20.0 * (np.arange(n) // 3), 3.5 * (np.arange(n) % 3)], axis=1)
        lane = np.arange(n) % 3
    elif layout == "stacked":  # pairs on one spot, in a line (equal bearings)
        xy = np.stack([40.0 * (np.arange(n) // 2), np.zeros(n)], axis=1)
    else:
        xy = np.stack([rng.uniform(0.0, 15.0 * max(n, 1), n), lane * 3.5
                       + rng.normal(0.0, 0.3, n)], axis=1)
    speed = rng.uniform(0.0, 30.0, n)
    speed[rng.random(n) < 0.2] = 0.0
    pairs: list[tuple[int, int]] = []
    for ln in range(3):
        rows = np.flatnonzero(lane == ln)
        rows = rows[np.argsort(xy[rows, 0], kind="stable")]
        pairs += [(int(f), int(lead)) for f, lead in itertools.pairwise(rows)
                  if rng.random() < 0.8]
        if rows.size and rng.random() < 0.5:
            pairs.append((int(rows[-1]), -1))
    if n and rng.random() < 0.5:  # a second relation of one vehicle (a lane change)
        pairs.append((int(rng.integers(n)), int(rng.integers(-1, n))))
    gap = rng.uniform(0.0, 60.0, len(pairs))
    gap[rng.random(len(pairs)) < 0.1] = 0.0
    if len(pairs) > 2:
        gap[1] = gap[0]
    return ToyScene(ids=list(ids), speed_mps=speed, xy_m=xy,
                    pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2), gap_m=gap,
                    accel_mps2=rng.normal(0.0, 1.5, n), lane_index=lane,
                    controlled=rng.random(n) < 0.5)


def random_sequence(seed: int, n: int, steps: int, layout: str) -> list[ToyScene]:
    rng = np.random.default_rng(seed)
    ids = [f"v{i}" for i in range(n)]
    next_id = n
    out = []
    for _ in range(steps):
        out.append(random_scene(rng, ids, layout))
        if ids and rng.random() < 0.4:
            ids.pop(int(rng.integers(len(ids))))
        if rng.random() < 0.4:
            ids.insert(int(rng.integers(len(ids) + 1)), f"v{next_id}")
            next_id += 1
    return out


def assert_close(got: np.ndarray, want: np.ndarray) -> None:
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)


def assert_same_run(scenes: list[ToyScene], cfg: FeatureConfig | None = None) -> None:
    """Both extractors step through ``scenes``: features, the tracked ids, posteriors and the
    previous states agree at every step; each step's features and posteriors stay as they
    were after later steps (no buffer is reused)."""
    fast, slow = FeatureExtractor(cfg), ReferenceExtractor(cfg)
    earlier: list[np.ndarray] = []
    for scene in scenes:
        got = fast.extract(scene)
        assert_close(got, slow.extract(scene))
        assert fast.tracker.ids == slow.tracker.ids
        assert_close(fast.tracker.log_posterior, slow.tracker.log_posterior)
        for a, b in zip(fast.tracker.previous_state, slow.tracker.previous_state, strict=True):
            np.testing.assert_array_equal(a, b)
        earlier += [got, got.copy(), fast.tracker.log_posterior,
                    fast.tracker.log_posterior.copy()]
    for k in range(0, len(earlier), 2):
        np.testing.assert_array_equal(earlier[k], earlier[k + 1])


@pytest.mark.parametrize("layout", ["random", "grid", "stacked"])
def test_features_equal_the_reference(layout: str) -> None:
    for n in (0, 1, 2, 3, 7, 20, DENSE_MAX - 1, DENSE_MAX, DENSE_MAX + 3):
        assert_same_run(random_sequence(n + 17, n, 6, layout))


def test_features_equal_the_reference_without_obstacles_and_on_edge_radii() -> None:
    # radius 20 m and sensor range 40 m: the grid layout has neighbours exactly at both
    cfg = FeatureConfig(include_virtual_obstacles=False)
    assert_same_run(random_sequence(3, 20, 6, "random"), cfg)
    edge = replace(FeatureConfig(), neighbourhood_radius_m=20.0, sensor_range_m=40.0)
    assert_same_run(random_sequence(4, 30, 4, "grid"), edge)
    assert_same_run(random_sequence(5, 30, 4, "stacked"), edge)


def test_features_equal_the_reference_on_the_golden_sequences() -> None:
    for n in (0, 1, 5, 20, DENSE_MAX):
        assert_same_run(scene_sequence(n, 8, seed=n + 1))


def test_occlusion_boundary_decides_like_the_reference() -> None:
    """An observer, an occluder j and a vehicle k on j's half-angle boundary (as far as
    floating point allows), rotated and shifted at random: the compiled cosine test decides
    as the reference's matrix product does, including the cases where the plain expression
    ``u0 v0 + u1 v1`` (one more rounding than BLAS's fused multiply-add) would decide the
    other way (there must be such cases, or the test could not tell the two apart)."""
    rng = np.random.default_rng(9)
    w = FeatureConfig().vehicle_half_width_m
    disagree = 0
    for _ in range(600):
        d_j = rng.uniform(2.0, 40.0)
        angle = np.arctan2(w, d_j)
        d_k = d_j + rng.uniform(0.0, 30.0)
        rot = rng.uniform(0.0, 2.0 * np.pi)
        xy = np.array([[0.0, 0.0], [d_j * np.cos(rot), d_j * np.sin(rot)],
                       [d_k * np.cos(angle + rot), d_k * np.sin(angle + rot)]])
        xy += rng.uniform(-100.0, 100.0, 2)
        delta = xy[0] - xy[1:]
        u = delta / np.sqrt((delta * delta).sum(axis=1))[:, None]
        cos_half = np.hypot(*delta[0]) / np.sqrt(np.hypot(*delta[0]) ** 2 + w**2)
        plain = u[1, 0] * u[0, 0] + u[1, 1] * u[0, 1]
        disagree += bool(((u @ u.T)[1, 0] > cos_half) != (plain > cos_half))
        scene = ToyScene(ids=["i", "j", "k"], speed_mps=np.zeros(3), xy_m=xy)
        np.testing.assert_array_equal(FeatureExtractor().extract(scene),
                                      ReferenceExtractor().extract(scene))  # no humans: exact
    assert disagree > 0


def test_idm_prediction_equals_the_reference() -> None:
    rng = np.random.default_rng(2)
    cfg = AggressivenessConfig()
    fast, slow = AggressivenessTracker(cfg), ReferenceTracker(cfg)
    h = 30
    args = (rng.uniform(0.0, 35.0, h), rng.normal(0.0, 5.0, h), rng.uniform(0.0, 80.0, h),
            rng.random(h) < 0.7)
    args[2][:3] = [0.0, 0.05, 0.1]  # gaps at and below the 0.1 m floor
    np.testing.assert_array_equal(fast.predicted_accel_mps2(*args),
                                  slow.predicted_accel_mps2(*args))


def test_scene_check_fast_path_equals_the_field_checks() -> None:
    """Valid scenes, also at the edges (-0.0 speed, zero gaps, obstacle leaders, the last
    index, unsigned and int32 indices, non-contiguous arrays), pass the compiled check with
    the same arrays as the field-by-field checks (into a CheckedScene built without its
    dataclass __init__: the same fields, still frozen)."""
    for n in (0, 1, 5, 30):
        for scene in random_sequence(n, n, 3, "random"):
            if n:
                scene.speed_mps[0] = -0.0
            variants = [scene, replace(scene, lane_index=scene.lane_index.astype(np.uint8),
                                       pairs=scene.pairs.astype(np.int32)),
                        replace(scene, xy_m=np.asfortranarray(scene.xy_m),
                                pairs=np.asfortranarray(scene.pairs))]
            for v in variants:
                fast, slow = check_scene(v), _check_fields(v, tuple(v.ids))
                assert type(fast) is CheckedScene and fast.ids == slow.ids
                assert sorted(vars(fast)) == sorted(f.name for f in fields(CheckedScene))
                with pytest.raises(FrozenInstanceError):
                    fast.gap_m = slow.gap_m  # type: ignore[misc]
                np.testing.assert_array_equal(fast.speed_ext, slow.speed_ext)
                for name in ("speed_mps", "accel_mps2", "lane_index", "xy_m", "controlled",
                             "pairs", "gap_m"):
                    np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))
                    assert getattr(fast, name).dtype == getattr(slow, name).dtype
                    assert getattr(fast, name).shape == getattr(slow, name).shape


@pytest.mark.parametrize(
    ("change", "message"),
    [
        # two problems: the first in the fixed order is named
        ({"speed_mps": [np.nan, 1.0], "gap_m": [-1.0]}, r"scene.speed_mps\[0\] = nan"),
        ({"xy_m": [[0.0, np.inf], [1.0, 0.0]], "pairs": [[0, 2]]}, r"scene.xy_m\[0, 1\] = inf"),
        ({"lane_index": [0, -1], "gap_m": [np.nan]}, "scene.lane_index must hold integers"),
        ({"lane_index": [0.0, 1.0]}, "scene.lane_index must hold integers"),
        ({"lane_index": np.array([0, 2**63], dtype=np.uint64)},
         "scene.lane_index must hold integers"),
        ({"pairs": [[0.0, 1.0]]}, r"scene.pairs must be an integer array of shape \(M, 2\)"),
        ({"pairs": [[1, -2]], "gap_m": [np.inf]}, r"scene.pairs\[0\] = \[1, -2\]"),
        ({"pairs": [[-1, 1]]}, r"scene.pairs\[0\] = \[-1, 1\]"),
        ({"pairs": [[0, 1], [2, 1]], "gap_m": [1.0, 1.0]}, r"scene.pairs\[1\] = \[2, 1\]"),
        ({"gap_m": [-0.5]}, r"scene.gap_m\[0\] = -0.5"),
        ({"controlled": [True]}, r"scene.controlled must have shape \(2,\)"),
    ],
)
def test_scene_check_names_the_first_problem(change: dict[str, object], message: str) -> None:
    scene = ToyScene(ids=["f", "l"], speed_mps=np.array([20.0, 15.0]),
                     xy_m=np.array([[0.0, 0.0], [30.0, 0.0]]), pairs=np.array([[0, 1]]),
                     gap_m=np.array([25.0]))
    for key, value in change.items():
        setattr(scene, key, np.asarray(value))
    with pytest.raises(ValueError, match=message):
        check_scene(scene)


def test_scene_ids_cache_still_checks() -> None:
    """``check_scene`` remembers the last accepted ids: the same ids again give the same tuple;
    other ids, ids of other types that compare equal and ids that repeat are checked again."""
    scene = ToyScene(ids=["a", "b"], speed_mps=np.zeros(2), xy_m=np.zeros((2, 2)))
    first = check_scene(scene).ids
    assert check_scene(replace(scene, ids=["a", "b"])).ids is first
    with pytest.raises(ValueError, match=r"scene.ids\[1\] = 'a' repeats scene.ids\[0\]"):
        check_scene(replace(scene, ids=["a", "a"]))
    numbered = check_scene(replace(scene, ids=[1, 2]))  # type: ignore[list-item]
    assert numbered.ids == ("1", "2")
    floats = check_scene(replace(scene, ids=[1.0, 2.0]))  # type: ignore[list-item]
    assert floats.ids == ("1.0", "2.0")
    named = check_scene(replace(scene, ids=list(np.array(["a", "b"]))))
    assert named.ids == ("a", "b") and all(type(v) is str for v in named.ids)


def test_tracker_update_checks_shapes_and_follows_ids() -> None:
    """The public tracker update names an array of the wrong length (the kernels do not check
    bounds) and agrees with the reference while ids come, stay, swap places and go."""
    cfg = AggressivenessConfig()
    fast, slow = AggressivenessTracker(cfg), ReferenceTracker(cfg)
    with pytest.raises(ValueError, match="gap_m"):
        fast.update(["a", "b"], np.ones(2), np.ones(2), np.ones(2), np.ones(3),
                    np.ones(2, dtype=bool))
    with pytest.raises(ValueError, match="has_leader"):
        fast.predicted_accel_mps2(np.ones(2), np.ones(2), np.ones(2), np.ones(1, dtype=bool))
    rng = np.random.default_rng(4)
    for ids in (["a"], ["a", "b"], ["b", "a"], ["b", "a"], ["c", "a"], [], ["a", "d"]):
        h = len(ids)
        args = (rng.uniform(0.0, 30.0, h), rng.normal(0.0, 1.0, h), rng.normal(0.0, 3.0, h),
                rng.uniform(0.0, 50.0, h), rng.random(h) < 0.7)
        assert_close(fast.update(ids, *args), slow.update(ids, *args))
        assert fast.ids == slow.ids
        assert_close(fast.log_posterior, slow.log_posterior)


def test_weights_below_the_smallest_normal_leave_the_normaliser() -> None:
    """The posterior update takes exp(u) < 2^-1022 as 0 (libm's slow path): rows with one 1 and
    many subnormal and tiny normal weights sum (numpy's pairwise order, as the kernel's) to
    the same bits; and a posterior that concentrates (the same scene step after step, most
    grid points below exp's normal range) follows the reference."""
    rng = np.random.default_rng(12)
    for _ in range(3000):
        u = rng.uniform(-760.0, -650.0, 216)
        mixed = rng.random(216) < rng.uniform(0.0, 0.3)
        u[mixed] = rng.uniform(-60.0, 0.0, int(mixed.sum()))
        u[rng.integers(216)] = 0.0
        weights = np.exp(u)
        assert np.add.reduce(weights) == np.add.reduce(np.where(u >= LOG_MIN_NORMAL, weights,
                                                                0.0))
    scene = random_sequence(6, 12, 1, "grid")[0]
    scene.controlled[:] = False
    fast, slow = FeatureExtractor(), ReferenceExtractor()
    for _ in range(150):
        assert_close(fast.extract(scene), slow.extract(scene))
        assert_close(fast.tracker.log_posterior, slow.tracker.log_posterior)
    shifted = fast.tracker.log_posterior - fast.tracker.log_posterior.max(axis=1, keepdims=True)
    assert np.count_nonzero(shifted < LOG_MIN_NORMAL) > shifted.size // 4

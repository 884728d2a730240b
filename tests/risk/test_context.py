"""Context features and recogniser."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from rarl_safe.risk.context import (
    ContextRecogniser,
    confusion,
    fit_context,
    load_default_context_params,
)
from rarl_safe.risk.context_features import (
    CONTEXT_FEATURE_NAMES,
    CONTEXT_NAMES,
    ContextFeatureTracker,
)
from rarl_safe.risk.scene import check_scene
from tests.risk.helpers import ToyScene

COL = {name: i for i, name in enumerate(CONTEXT_FEATURE_NAMES)}


@dataclass
class KindScene(ToyScene):
    pair_kind: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int8))
    lane_ids: list[str] = field(default_factory=list)


def scene(x: float, lane: int, kinds: list[int]) -> KindScene:
    return KindScene(ids=["ego", "lead"], speed_mps=np.array([10.0, 8.0]),
                     xy_m=np.array([[x, 3.5 * lane], [x + 30.0, 0.0]]),
                     pairs=np.array([[0, 1], [0, -1]]), gap_m=np.array([25.0, 40.0]),
                     lane_index=np.array([lane, 0]), pair_kind=np.array(kinds),
                     lane_ids=[f"e_{lane}", "e_0"])


def test_features_read_obstacle_kinds_and_lane_changes() -> None:
    tracker = ContextFeatureTracker(0.1)
    s0 = scene(0.0, 0, [0, 1])
    f0 = tracker.extract(check_scene(s0), s0)
    assert f0[0, COL["leader_gap_m"]] == 25.0 and f0[0, COL["light_gap_m"]] == 40.0
    assert f0[0, COL["pedestrian_gap_m"]] == 150.0
    assert f0[0, COL["leader_headway_s"]] == pytest.approx(2.0)
    s1 = scene(1.0, 1, [0, 3])
    f1 = tracker.extract(check_scene(s1), s1)
    assert f1[0, COL["since_lane_change_s"]] == 0.0 and f1[0, COL["pedestrian_gap_m"]] == 40.0
    s2 = scene(2.0, 1, [0, 3])
    assert tracker.extract(check_scene(s2), s2)[0, COL["since_lane_change_s"]] == \
        pytest.approx(0.1)
    plain = ToyScene(ids=["a"], speed_mps=np.array([1.0]), xy_m=np.zeros((1, 2)))
    out = ContextFeatureTracker().extract(check_scene(plain), plain)
    assert out.shape == (1, len(CONTEXT_FEATURE_NAMES)) and np.isfinite(out).all()


def test_fit_recovers_a_threshold_rule() -> None:
    rng = np.random.default_rng(0)
    x = np.zeros((3000, len(CONTEXT_FEATURE_NAMES)))
    x[:, COL["speed_mps"]] = rng.uniform(0, 30, 3000)
    x[:, COL["light_gap_m"]] = rng.uniform(0, 150, 3000)
    y = np.where(x[:, COL["light_gap_m"]] < 50.0, 6, 0)
    params = fit_context(x, y, rng)
    pred = params.predict(x)
    assert (pred == y).mean() > 0.98
    assert confusion(y, pred).sum() == 3000


def test_shipped_recogniser_runs_online() -> None:
    params = load_default_context_params()
    rec = ContextRecogniser(params)
    p = rec.update(scene(0.0, 0, [0, 1]))
    assert p.shape == (2, len(CONTEXT_NAMES))
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    with pytest.raises(ValueError, match="finite"):
        params.probabilities(np.full((1, len(CONTEXT_FEATURE_NAMES)), np.nan))


@dataclass
class JunctionScene(KindScene):
    lane_pos_m: np.ndarray = field(default_factory=lambda: np.zeros(0))
    conflicts: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    conflict_ego_dist_m: np.ndarray = field(default_factory=lambda: np.zeros(0))


def junction_scene(pos: float, lane: str, conflicts: list[tuple[int, int]],
                   dist: list[float]) -> JunctionScene:
    return JunctionScene(ids=["ego", "foe"], speed_mps=np.array([8.0, 8.0]),
                         xy_m=np.array([[pos, 0.0], [0.0, 40.0]]), lane_ids=[lane, "ring_0"],
                         lane_pos_m=np.array([pos, 5.0]), conflicts=np.array(conflicts),
                         conflict_ego_dist_m=np.array(dist))


def test_junction_features_read_conflicts_internal_lanes_and_learned_lane_lengths() -> None:
    tracker = ContextFeatureTracker(0.1)
    steps = [junction_scene(60.0, "in_0", [(0, 1), (0, 1)], [30.0, 12.5]),
             junction_scene(95.0, "in_0", [], []),
             junction_scene(1.0, ":j_0_0", [(0, 1)], [4.0])]
    out = [tracker.extract(check_scene(s), s) for s in steps]
    first, second, inside = out
    assert first[0, COL["conflict_point_m"]] == 12.5  # the closer of the two crossings
    assert first[0, COL["conflict_foes"]] == 1.0  # one foe, however many crossing points
    assert first[1, COL["conflict_point_m"]] == 150.0 and first[1, COL["conflict_foes"]] == 0.0
    assert second[0, COL["conflict_point_m"]] == 150.0
    # the lane's length is unknown until a vehicle has left it
    assert first[0, COL["lane_remaining_m"]] == 150.0 == second[0, COL["lane_remaining_m"]]
    assert (first[0, COL["in_junction"]], inside[0, COL["in_junction"]]) == (0.0, 1.0)
    again = junction_scene(70.0, "in_0", [], [])
    again.ids = ["next", "foe"]
    assert tracker.extract(check_scene(again), again)[0, COL["lane_remaining_m"]] == 25.0
    bad = junction_scene(60.0, "in_0", [(0, 1)], [1.0, 2.0])
    with pytest.raises(ValueError, match="conflict_ego_dist_m"):
        ContextFeatureTracker().extract(check_scene(bad), bad)


def test_fast_scorer_equals_the_basis_product_and_old_recognisers_still_load(
        tmp_path: Path) -> None:
    from rarl_safe.risk.context import ContextParams, design, softmax
    from rarl_safe.risk.context_features import LEGACY_CONTEXT_FEATURE_NAMES

    rng = np.random.default_rng(1)
    x = np.abs(rng.normal(0.0, 40.0, (400, len(CONTEXT_FEATURE_NAMES))))
    x[:20] = 150.0
    x[20:40, COL["leader_gap_m"]] = 20.0  # exactly on a bin edge
    y = rng.integers(0, len(CONTEXT_NAMES), 400)
    for names in (CONTEXT_FEATURE_NAMES, LEGACY_CONTEXT_FEATURE_NAMES):
        cols = [COL[n] for n in names]
        params = fit_context(x[:, cols], y, rng, feature_names=names)
        want = softmax(design(x[:, cols], params.feature_mean, params.feature_std, names)
                       @ params.weights)
        np.testing.assert_allclose(params.probabilities(x[:, cols]), want, atol=1e-12)
        # the tracker's full width is accepted too: the recogniser picks its columns
        np.testing.assert_allclose(params.probabilities(x), want, atol=1e-12)
        params.save(tmp_path / "p.json")
        loaded = ContextParams.from_json_dict(json.loads((tmp_path / "p.json").read_text()))
        assert loaded.feature_names == names
        np.testing.assert_array_equal(loaded.probabilities(x), params.probabilities(x))

"""Regression: the risk step reproduces recorded outputs, and the grid neighbour search
finds exactly the dense neighbours.

``data/golden_risk_step.json`` holds the features and posteriors that the pipeline gave
on the scene sequences below before it was optimised for speed (the optimised code was
checked equal to that implementation: exactly up to ``DENSE_MAX`` vehicles, to 1e-12
relative above). Regenerate it only for an intentional change of results.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rarl_safe.risk import (
    FEATURE_NAMES,
    FeatureConfig,
    FeatureExtractor,
    RiskConfig,
    RiskEstimator,
    load_default_params,
)
from rarl_safe.risk.neighbours import (
    AGGRESSIVE,
    DENSE_MAX,
    DENSITY,
    OCCLUDED,
    SPEED_VAR,
    dense_neighbourhood,
    neighbour_pairs,
)
from rarl_safe.risk.scene import check_scene
from tests.risk.helpers import ToyScene, synthetic_params

GOLDEN = json.loads((Path(__file__).parent / "data" / "golden_risk_step.json").read_text())


def scene_sequence(n: int, steps: int, seed: int) -> list[ToyScene]:
    """A multi-lane road whose vehicles drift; some leave, new ones enter, leaders follow lanes
    (with a red light ahead of the first lane's head)."""
    rng = np.random.default_rng(seed)
    lanes = 3
    x = rng.uniform(0.0, 12.0 * max(n, 1), n)
    lane = rng.integers(0, lanes, n)
    speed = rng.uniform(0.0, 30.0, n)
    speed[rng.random(n) < 0.15] = 0.0
    ids = [f"v{i}" for i in range(n)]
    next_id = n
    out = []
    for _ in range(steps):
        accel = rng.normal(0.0, 1.0, len(ids))
        speed = np.maximum(speed + 0.1 * accel, 0.0)
        x = x + 0.1 * speed
        xy = np.stack([x, lane * 3.5 + rng.normal(0.0, 0.3, len(ids))], axis=1)
        pairs: list[tuple[int, int]] = []
        gaps: list[float] = []
        for ln in range(lanes):
            rows = np.flatnonzero(lane == ln)
            rows = rows[np.argsort(x[rows])]
            for f, lead in itertools.pairwise(rows):
                pairs.append((int(f), int(lead)))
                gaps.append(max(x[lead] - x[f] - 5.0, 0.0))
            if ln == 0 and rows.size:
                pairs.append((int(rows[-1]), -1))
                gaps.append(rng.uniform(0.0, 60.0))
        if len(gaps) > 2:
            gaps[1] = gaps[0]  # equal gaps
        controlled = (np.arange(len(ids)) + seed) % 3 != 0
        out.append(ToyScene(ids=list(ids), speed_mps=speed.copy(), xy_m=xy,
                            pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2),
                            gap_m=np.array(gaps), accel_mps2=accel, lane_index=lane.copy(),
                            controlled=controlled))
        if len(ids) > 2 and rng.random() < 0.3:  # one leaves
            keep = np.ones(len(ids), dtype=bool)
            keep[rng.integers(len(ids))] = False
            ids = [v for v, k in zip(ids, keep, strict=True) if k]
            x, lane, speed = x[keep], lane[keep], speed[keep]
        if rng.random() < 0.3:  # one enters
            ids = [*ids, f"v{next_id}"]
            next_id += 1
            x = np.append(x, rng.uniform(0.0, x.max(initial=10.0)))
            lane = np.append(lane, rng.integers(0, lanes))
            speed = np.append(speed, rng.uniform(0.0, 30.0))
    return out


@pytest.mark.parametrize("case", sorted(GOLDEN["estimates"]))
def test_estimator_reproduces_recorded_posteriors(case: str) -> None:
    name, size = case.split("/")
    params = load_default_params()
    if name == "evidence":  # a particle filter with evidence (the general weighting path)
        params = replace(synthetic_params(), particle_evidence_weight=0.5)
    n = int(size[1:])
    estimator = RiskEstimator(params, np.random.default_rng(7), RiskConfig())
    for scene, want in zip(scene_sequence(n, 6, seed=n), GOLDEN["estimates"][case], strict=True):
        got = estimator.update(scene)
        assert list(got.ids) == want["ids"]
        for field in ("mean", "upper_quantile", "variance"):
            np.testing.assert_allclose(getattr(got, field), want[field], rtol=1e-12, atol=1e-14)
        for member, mean in want["members"].items():
            np.testing.assert_allclose(got.members[member].mean, mean, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("case", sorted(GOLDEN["features"]))
def test_features_reproduce_recorded_values(case: str) -> None:
    n = int(case[1:])
    extractor = FeatureExtractor()
    for scene, want in zip(scene_sequence(n, 4, seed=100 + n), GOLDEN["features"][case],
                           strict=True):
        np.testing.assert_allclose(extractor.extract(scene), np.array(want), rtol=1e-12,
                                   atol=1e-12)


def test_neighbour_pairs_are_the_dense_ones() -> None:
    rng = np.random.default_rng(3)
    xy = np.concatenate([rng.uniform(-300.0, 300.0, (300, 2)),
                         np.array([[0.0, 0.0], [100.0, 0.0], [0.0, -100.0], [200.0, 0.0]])])
    rows, cols, dist = neighbour_pairs(xy, 100.0)
    delta = xy[:, None, :] - xy[None, :, :]
    full = np.sqrt((delta**2).sum(axis=2))
    near = full <= 100.0
    np.fill_diagonal(near, False)
    want_rows, want_cols = np.nonzero(near)
    np.testing.assert_array_equal(rows, want_rows)
    np.testing.assert_array_equal(cols, want_cols)
    np.testing.assert_array_equal(dist, full[want_rows, want_cols])


def direct_neighbourhood(scene: ToyScene, cfg: FeatureConfig, score: np.ndarray) -> np.ndarray:
    """The dense neighbourhood features in their direct (N, N, N) formulation (the code before
    the occlusion test was reordered for speed): columns density, speed variance, occluded
    share, neighbour aggressiveness."""
    xy, speed, n = scene.xy_m, scene.speed_mps, len(scene.ids)
    delta = xy[:, None, :] - xy[None, :, :]
    dist = np.sqrt(delta[:, :, 0] ** 2 + delta[:, :, 1] ** 2)
    within = dist <= cfg.neighbourhood_radius_m
    near = within & ~np.eye(n, dtype=bool)
    group = within.astype(float)
    size = group.sum(axis=1)
    count = size - 1.0
    hot = scene.lane_index[:, None] == np.arange(int(scene.lane_index.max()) + 1)
    density = count / (2.0 * cfg.neighbourhood_radius_m / 1000.0) / (group @ hot > 0).sum(1)
    mean = group @ speed / size
    var = np.maximum(group @ (speed * speed) / size - mean * mean, 0.0)
    unit = delta / np.maximum(dist, 1e-9)[:, :, None]
    cosine = unit @ unit.transpose(0, 2, 1)  # [i, k, j]
    cos_half = np.full((n, n), np.inf)
    np.divide(dist, np.sqrt(dist * dist + cfg.vehicle_half_width_m**2), out=cos_half,
              where=near)
    covered = (cosine > cos_half[:, None, :]) & (dist[:, None, :] < dist[:, :, None])
    hidden = (covered.any(axis=2) | (dist > cfg.sensor_range_m)) & near
    occluded = np.count_nonzero(hidden, axis=1) / np.maximum(count, 1.0)
    return np.stack([density, var, occluded, np.max(near * score, axis=1)], axis=1)


@pytest.mark.parametrize("layout", ["random", "grid", "stacked"])
def test_dense_neighbourhood_equals_the_direct_formulation(layout: str) -> None:
    """Density, occlusion and neighbour aggressiveness bit for bit (the speed variance to
    rounding), also with exact ties: equal distances and bearings on a grid, vehicles on the
    same spot, neighbours exactly at the radius and at the sensor range."""
    rng = np.random.default_rng(5)
    cfg = FeatureConfig()
    for n in (1, 2, 7, 20, DENSE_MAX):
        if layout == "random":
            xy = rng.uniform(-120.0, 120.0, (n, 2))
        elif layout == "grid":  # lanes 3.5 m apart, slots 20 m apart: 80 m and 100 m occur
            xy = np.stack([20.0 * (np.arange(n) // 3), 3.5 * (np.arange(n) % 3)], axis=1)
        else:  # pairs of vehicles on the same spot, in a line
            xy = np.stack([40.0 * (np.arange(n) // 2), np.zeros(n)], axis=1)
        scene = ToyScene(ids=[f"v{i}" for i in range(n)], speed_mps=rng.uniform(0.0, 30.0, n),
                         xy_m=xy, lane_index=np.arange(n) % 3)
        score = rng.uniform(0.0, 1.0, n) * (rng.random(n) < 0.5)
        out = np.full((n, len(FEATURE_NAMES)), np.nan)
        dense_neighbourhood(check_scene(scene), cfg, score, out)
        got = out[:, [DENSITY, SPEED_VAR, OCCLUDED, AGGRESSIVE]]
        want = direct_neighbourhood(scene, cfg, score)
        # the decisions and counts exactly; the speed variance's sums (plain running sums in
        # the kernel, BLAS products here) to rounding
        np.testing.assert_array_equal(got[:, [0, 2, 3]], want[:, [0, 2, 3]])
        np.testing.assert_allclose(got[:, 1], want[:, 1], rtol=1e-12, atol=1e-9)

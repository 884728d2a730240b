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

from rarl_safe.risk import FeatureExtractor, RiskConfig, RiskEstimator, load_default_params
from rarl_safe.risk.neighbours import neighbour_pairs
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

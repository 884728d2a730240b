"""The optimised risk step gives the same features and posteriors as the previous code.

``tests/risk/reference`` holds the modules as they were before the speed work; both pipelines
run on the same synthetic scene sequences (vehicles appearing and vanishing, humans,
stationary obstacles, standstill, equal gaps) with the same seeds. Up to ``DENSE_MAX``
vehicles the results must be identical; above, the grid neighbour search sums the speed
variance in another order (rounding only), so 1e-12 relative.
"""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from rarl_safe.risk import (
    EnsembleConfig,
    FeatureConfig,
    FeatureExtractor,
    ParticleFilterConfig,
    RiskConfig,
    RiskEstimator,
    load_default_params,
)
from rarl_safe.risk.estimate import RiskEstimate
from rarl_safe.risk.neighbours import DENSE_MAX, neighbour_pairs
from tests.risk.helpers import ToyScene, synthetic_params
from tests.risk.reference.estimate import RiskEstimate as RefEstimate
from tests.risk.reference.estimator import RiskEstimator as RefEstimator
from tests.risk.reference.features import FeatureExtractor as RefExtractor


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
        pairs, gaps = [], []
        for ln in range(lanes):
            rows = np.flatnonzero(lane == ln)
            rows = rows[np.argsort(x[rows])]
            for f, lead in itertools.pairwise(rows):
                pairs.append((f, lead))
                gaps.append(max(x[lead] - x[f] - 5.0, 0.0))
            if ln == 0 and rows.size:
                pairs.append((rows[-1], -1))
                gaps.append(rng.uniform(0.0, 60.0))
        if len(gaps) > 2:
            gaps[1] = gaps[0]  # equal gaps
        controlled = (np.arange(len(ids)) + seed) % 3 != 0
        out.append(ToyScene(ids=list(ids), speed_mps=speed.copy(), xy_m=xy, pairs=pairs,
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


def assert_same(got: RiskEstimate, want: RefEstimate, exact: bool) -> None:
    assert got.ids == want.ids
    assert list(got.members) == list(want.members)
    pairs = [(got, want)] + [(got.members[m], want.members[m]) for m in got.members]
    for a, b in pairs:
        for name in ("mean", "variance", "upper_quantile"):
            if exact:
                np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            else:
                np.testing.assert_allclose(getattr(a, name), getattr(b, name),
                                           rtol=1e-12, atol=1e-12)


CONFIGS = {
    "default": RiskConfig(),
    "k256": RiskConfig(particle=ParticleFilterConfig(n_particles=256)),
    "lean": RiskConfig(ensemble=EnsembleConfig(update_unweighted_members=False)),
    "no_obstacles": RiskConfig(features=FeatureConfig(include_virtual_obstacles=False)),
}


@pytest.mark.parametrize("n", [0, 1, 4, 20, DENSE_MAX, DENSE_MAX + 1, 150])
@pytest.mark.parametrize("config", sorted(CONFIGS))
@pytest.mark.parametrize("shipped", [True, False])
def test_estimator_matches_reference(n: int, config: str, shipped: bool) -> None:
    params = load_default_params() if shipped else synthetic_params()
    if not shipped:  # a particle filter with evidence (the general weighting path)
        params = replace(params, particle_evidence_weight=0.5)
    cfg = CONFIGS[config]
    fast = RiskEstimator(params, np.random.default_rng(7), cfg)
    slow = RefEstimator(params, np.random.default_rng(7), cfg)
    exact = n <= DENSE_MAX
    for scene in scene_sequence(n, 12, seed=n):
        assert_same(fast.update(scene), slow.update(scene), exact)
        np.testing.assert_array_equal(fast.particle.resampled, slow.particle.resampled)
        np.testing.assert_allclose(fast.particle.weight, slow.particle.weight,
                                   rtol=0.0 if exact else 1e-12, atol=0.0 if exact else 1e-12)


@pytest.mark.parametrize("n", [3, 30, DENSE_MAX + 1, 400])
def test_features_match_reference(n: int) -> None:
    fast, slow = FeatureExtractor(), RefExtractor()
    for scene in scene_sequence(n, 8, seed=100 + n):
        got, want = fast.extract(scene), slow.extract(scene)
        if n <= DENSE_MAX:
            np.testing.assert_array_equal(got, want)
        else:
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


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

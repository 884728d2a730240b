"""The estimator's compiled kernels equal the numpy reference (``reference_estimator.py``) bit
for bit: sums, resampling, the whole step on scene sequences, and the decisions at exact ties
(ESS at the threshold, cumulative weight at the quantile, tied logits at the clip bound)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pytest

from rarl_safe.risk import RiskConfig, RiskEstimator, RiskParams, load_default_params
from rarl_safe.risk._kernels_sum import pairwise_sum
from rarl_safe.risk.config import EnsembleConfig, ParticleFilterConfig
from rarl_safe.risk.particle import ParticleFilter, systematic_resample
from rarl_safe.risk.scene import RiskScene, check_scene
from tests.risk.helpers import synthetic_params
from tests.risk.reference_estimator import (
    reference_particle_update,
    reference_systematic_resample,
    reference_update,
)
from tests.risk.test_fast_path import scene_sequence


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal arrays, element by element, the sign of zero included."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and bool(
        np.array_equal(a.view(np.uint8), b.view(np.uint8)))


def test_pairwise_sum_is_numpys() -> None:
    rng = np.random.default_rng(0)
    for n in [*range(0, 300), 383, 512, 1000, 1031, 5000]:
        for scale in (1.0, 1e8):
            a = (rng.standard_normal(n) * rng.random(n) ** 4) * scale
            assert pairwise_sum(a) == np.add.reduce(a), n


@pytest.mark.parametrize("rows", [1, 2, 7])
def test_systematic_resample_equals_reference(rows: int) -> None:
    rng = np.random.default_rng(rows)
    for k in (2, 5, 64, 256):
        w = rng.random((rows, k)) ** 6
        w[0, rng.integers(k)] += 50.0  # a spike
        w /= w.sum(axis=1, keepdims=True)
        got = systematic_resample(w, np.random.default_rng(9))
        want = reference_systematic_resample(w, np.random.default_rng(9))
        np.testing.assert_array_equal(got, want)
    # rows whose running sum overshoots 1 before the last slot (rounding; the last weight
    # too small to count): an unsorted flat cumulative array, where the binary search's
    # exact steps matter
    overshoots = 0
    for seed in range(60):
        w = rng.random((rows, 8))
        w[:, -1] = 1e-18
        w /= np.add.reduce(w, axis=1, keepdims=True)
        overshoots += int(np.count_nonzero(np.add.accumulate(w, axis=1)[:, -2] > 1.0))
        np.testing.assert_array_equal(systematic_resample(w, np.random.default_rng(seed)),
                                      reference_systematic_resample(
                                          w, np.random.default_rng(seed)))
    assert overshoots > 0


def step_both(a: RiskEstimator, b: RiskEstimator, scenes: Sequence[RiskScene]) -> None:
    """Step ``a`` through the kernels and ``b`` through the reference; every output, every
    member and the filters' state must agree bit for bit."""
    for scene in scenes:
        checked = check_scene(scene)
        raw = a.extractor.extract(checked).copy()
        b.extractor.extract(check_scene(scene))  # keeps b's extractor state in step
        got = a._update(checked.ids, raw.copy())
        want = reference_update(b, checked.ids, raw.copy())
        assert got.ids == want.ids
        for field in ("mean", "variance", "upper_quantile"):
            assert same_bits(getattr(got, field), getattr(want, field)), field
        assert sorted(got.members) == sorted(want.members)
        for name, member in got.members.items():
            for field in ("mean", "variance", "upper_quantile"):
                assert same_bits(getattr(member, field), getattr(want.members[name], field)), (
                    name, field)
        pa, pb = a.particle, b.particle
        for field in ("logit", "weight", "ess", "resampled"):
            assert same_bits(getattr(pa, field), getattr(pb, field)), field
        assert same_bits(a.kalman.risk, b.kalman.risk) and same_bits(a.kalman.var, b.kalman.var)


def twin(params: RiskParams, cfg: RiskConfig | None = None,
         seed: int = 7) -> tuple[RiskEstimator, RiskEstimator]:
    return (RiskEstimator(params, np.random.default_rng(seed), cfg),
            RiskEstimator(params, np.random.default_rng(seed), cfg))


@pytest.mark.parametrize("n", [0, 1, 2, 5, 20, 48, 60])
def test_step_equals_reference_on_scene_sequences(n: int) -> None:
    """Vehicles entering and leaving, missing leaders, stopped vehicles (infinite TTC)."""
    step_both(*twin(load_default_params()), scene_sequence(n, 15, seed=n))


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.5, 1.0, 2.0])  # numpy: 0.5 sqrt, 2 square
def test_step_equals_reference_with_particle_evidence(alpha: float) -> None:
    params = replace(synthetic_params(), particle_evidence_weight=alpha)
    step_both(*twin(params), scene_sequence(12, 20, seed=3))


@pytest.mark.parametrize("cfg", [
    RiskConfig(particle=ParticleFilterConfig(n_particles=256)),
    RiskConfig(particle=ParticleFilterConfig(n_particles=5, ess_fraction=1.0)),
    RiskConfig(ensemble=EnsembleConfig(update_unweighted_members=False)),
], ids=["k256", "k5-always-resample", "weighted-only"])
def test_step_equals_reference_with_other_configs(cfg: RiskConfig) -> None:
    step_both(*twin(load_default_params(), cfg), scene_sequence(10, 10, seed=5))


def filters(k: int, quantile: float = 0.9, alpha: float = 1.0,
            **cfg: float) -> tuple[ParticleFilter, ParticleFilter]:
    config = ParticleFilterConfig(n_particles=k, **cfg)
    return tuple(ParticleFilter(config, 0.05, quantile, np.random.default_rng(1), alpha)
                 for _ in range(2))  # type: ignore[return-value]


def compare_filters(a: ParticleFilter, b: ParticleFilter, ids: list[str],
                    log_lr: np.ndarray) -> np.ndarray:
    got = np.empty((3, len(ids)))
    want = np.empty((3, len(ids)))
    a.update(ids, log_lr, out=got)
    reference_particle_update(b, ids, log_lr, want)
    assert same_bits(got, want)
    for field in ("logit", "weight", "ess", "resampled"):
        assert same_bits(getattr(a, field), getattr(b, field)), field
    return a.resampled


def test_ess_exactly_at_the_threshold_is_not_resampled() -> None:
    """Half the weights 1/32, half 0: ESS is exactly 32 = 0.5 K, and ``<`` keeps the row;
    a row just below resamples. (alpha = 0: the factors are 1, the weights stay.)"""
    a, b = filters(64, alpha=0.0, walk_std=0.1)
    ids = ["x", "y"]
    for pf in (a, b):
        pf.update(ids, np.zeros(2))
        pf.weight[:] = 0.0
        pf.weight[:, :32] = 1.0 / 32.0
        pf.weight[1, 0] += 1e-3  # a little more concentrated
        pf.weight[1] /= pf.weight[1].sum()
    resampled = compare_filters(a, b, ids, np.zeros(2))
    assert a.ess[0] == 32.0 and not resampled[0]
    assert a.ess[1] < 32.0 and resampled[1]


def test_cumulative_weight_exactly_at_the_quantile() -> None:
    """Weights in powers of two, so the running sum hits the level 0.75 exactly: the slot is
    the first that reaches it, in both implementations."""
    a, b = filters(8, quantile=0.75, alpha=0.0, walk_std=0.1)
    ids = ["x"]
    for pf in (a, b):
        pf.update(ids, np.zeros(1))
        pf.weight[:] = [0.25, 0.25, 0.25, 0.25, 0.0, 0.0, 0.0, 0.0]
    compare_filters(a, b, ids, np.zeros(1))


def test_tied_logits_at_the_clip_bound() -> None:
    """Many particles pushed to the clip bound tie after the transition: the quantile's
    cumulative sum runs over them in numpy's argsort order in both implementations."""
    a, b = filters(64, alpha=1.0, walk_std=0.05, logit_bound=3.0)
    ids = [f"v{i}" for i in range(6)]
    rng = np.random.default_rng(2)
    for step in range(30):
        log_lr = rng.normal(0.0, 2.0, len(ids))
        log_lr[step % len(ids)] = 40.0  # beyond the ratio bound too
        for pf in (a, b):
            if step == 0:
                pf.update(ids, np.zeros(len(ids)))
                pf.logit[:, ::2] = 50.0  # clipped to the bound by the next transition
                pf.logit[:, 1::4] = -50.0
                pf.weight[:] = rng.random(pf.weight.shape) if pf is a else a.weight
        compare_filters(a, b, ids, log_lr)
    assert np.count_nonzero(np.abs(a.logit) == 3.0) > 0


def test_lost_weights_restart_uniform() -> None:
    a, b = filters(16)
    ids = ["x", "y"]
    for pf in (a, b):
        pf.update(ids, np.zeros(2))
        pf.weight[0] = 0.0
    compare_filters(a, b, ids, np.array([1.0, -1.0]))
    assert a.resampled[0] or np.all(a.weight[0] > 0.0)


def test_bad_features_still_raise_before_the_kernels() -> None:
    est = RiskEstimator(load_default_params(), np.random.default_rng(0))
    features = np.zeros((2, len(est.params.feature_names)))
    features[1, 3] = np.nan
    with pytest.raises(ValueError, match=r"features\[1, 3\]"):
        est.update_features(["a", "b"], features)


@pytest.mark.slow
def test_step_equals_reference_on_a_sumo_rollout() -> None:
    world_mod = pytest.importorskip("scenarios.sumo")
    from scenarios.sumo.reference import idm_accel
    a, b = twin(load_default_params(), seed=0)
    scenes = []
    with world_mod.World("highway-merge-v0", np.random.default_rng(0), demand="medium",
                         duration_s=600.0) as world:
        scene = world.start()
        for _ in range(300):
            scene = world.step(idm_accel(scene))
            checked = check_scene(scene)
            scenes.append(checked)
            if len(scenes) >= 60:  # compare in chunks: scenes are not kept long
                step_both(a, b, scenes)
                scenes = []
    step_both(a, b, scenes)


def test_wrong_shapes_raise_before_the_kernels() -> None:
    """The kernels do not check bounds: the Python side names the array of a wrong shape."""
    pf, _ = filters(8)
    with pytest.raises(ValueError, match="log_lr"):
        pf.update(["a", "b"], np.zeros(3))
    with pytest.raises(ValueError, match="out"):
        pf.update(["a", "b"], np.zeros(2), out=np.empty((3, 3)))
    est = RiskEstimator(load_default_params(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="measurement"):
        est.kalman.update_projected(["a"], np.zeros(2))
    with pytest.raises(ValueError, match="weight"):
        systematic_resample(np.full(4, 0.25), np.random.default_rng(0))

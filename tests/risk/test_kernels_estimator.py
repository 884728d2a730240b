"""The estimator's compiled kernels against the numpy reference (``reference_estimator.py``):
sums and resampling bit for bit, the whole step on scene sequences to rounding (relative 1e-12,
absolute 1e-15: libm's and the kernels' own ``exp``, ``tanh`` and sums, the quantile's own
selection), the decisions at exact ties exactly (ESS at the threshold, cumulative weight at
the quantile, tied logits at the clip bound), and each step's estimate still valid after the
next step."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np
import pytest

from rarl_safe.risk import RiskConfig, RiskEstimator, RiskParams, load_default_params
from rarl_safe.risk.calibration import PROB_FLOOR
from rarl_safe.risk.config import EnsembleConfig, ParticleFilterConfig
from rarl_safe.risk.kernels.particle import exp_neg_into, weighted_upper
from rarl_safe.risk.kernels.sum import pairwise_sum
from rarl_safe.risk.particle import ParticleFilter, systematic_resample
from rarl_safe.risk.scene import RiskScene, check_scene
from tests.risk.helpers import synthetic_params
from tests.risk.reference_estimator import (
    reference_particle_update,
    reference_systematic_resample,
    reference_update,
)
from tests.risk.test_fast_path import scene_sequence

RTOL, ATOL = 1e-12, 1e-15
LARGEST: dict[str, float] = {}
"""The largest differences seen per comparison (:func:`record`)."""


def close(got: np.ndarray, want: np.ndarray, what: str) -> None:
    """``got`` equals ``want`` to rounding; records the largest relative difference."""
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=ATOL, err_msg=what)
    record(got, want, what)


def record(got: np.ndarray, want: np.ndarray, what: str) -> None:
    """The largest relative difference where ``|want| >= 1e-3`` (below, the absolute
    tolerance decides) and the largest absolute one."""
    diff = np.abs(np.asarray(got, dtype=float) - want)
    big = np.abs(want) >= ATOL / RTOL
    if np.any(big):
        rel = float(np.max(diff[big] / np.abs(want[big])))
        LARGEST[what] = max(LARGEST.get(what, 0.0), rel)
    if diff.size:
        key = f"{what} (absolute)"
        LARGEST[key] = max(LARGEST.get(key, 0.0), float(np.max(diff)))


def cancellation(mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """The rounding error of a variance computed as ``E[r^2] - mean^2`` (both
    implementations): a few ulp of ``E[r^2]``. A posterior squeezed against risk 1 has a
    variance far below it (the reference's own value is noise there), so the particle filter's
    variance is compared to this absolute tolerance besides the relative one."""
    return 16.0 * np.finfo(float).eps * (mean * mean + var)


def close_var(got: np.ndarray, want: np.ndarray, bound: np.ndarray, what: str) -> None:
    """A variance to rounding: relative 1e-12, or within the cancellation ``bound``."""
    excess = np.abs(got - want) - (RTOL * np.abs(want) + ATOL + bound)
    assert np.all(excess <= 0.0), (what, got, want, bound)
    record(got, np.asarray(want, dtype=float), what)


def particle_var_bound(est: RiskEstimator, raw: np.ndarray, mapped_mean: np.ndarray,
                       ) -> np.ndarray:
    """:func:`cancellation` of the particle filter's raw estimate ``raw`` (3, N), through its
    calibration map's delta method (``variance * slope^2``) when it has one."""
    bound = cancellation(raw[0], raw[1])
    scale, bias = np.asarray(est.params.member_calibration, dtype=float)[0]
    if scale == 1.0 and bias == 0.0:
        return bound
    q = np.clip(raw[0], PROB_FLOOR, 1.0 - PROB_FLOOR)
    slope = scale * mapped_mean * (1.0 - mapped_mean) / (q * (1.0 - q))
    return np.asarray(bound * slope * slope)


#: The Kalman member's censored variance (libm's ``erfc`` in the kernel, scipy's ``ndtr`` in
#: the reference) through its calibration map's delta method: near risk 1 the map's slope
#: ``1 / (q (1 - q))`` turns last-bit differences of the raw mean into relative differences
#: of up to about 1e-11 of the mapped variance (measured 7e-12 at a mapped mean of 0.9995).
KALMAN_VAR_RTOL = 1e-10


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
    member and the filters' state must agree to rounding, the resampled rows exactly."""
    for scene in scenes:
        checked = check_scene(scene)
        raw = a.extractor.extract(checked).copy()
        b.extractor.extract(check_scene(scene))  # keeps b's extractor state in step
        got = a._update(checked.ids, raw.copy())
        raw_particle = np.zeros((3, len(checked.ids)))
        want = reference_update(b, checked.ids, raw.copy(), raw_particle)
        assert got.ids == want.ids
        bound = np.zeros(len(checked.ids))
        if a._run[0]:
            bound = particle_var_bound(b, raw_particle, want.members["particle"].mean)
        for field in ("mean", "upper_quantile"):
            close(getattr(got, field), getattr(want, field), f"ensemble.{field}")
        kalman_bound = np.zeros(len(checked.ids))
        if a._run[1]:
            kalman_bound = KALMAN_VAR_RTOL * np.abs(want.members["kalman"].variance)
        close_var(got.variance, want.variance, a._weights[0] * bound
                  + a._weights[1] * kalman_bound, "ensemble.variance")
        assert sorted(got.members) == sorted(want.members)
        for name, member in got.members.items():
            for field in ("mean", "variance", "upper_quantile"):
                if name == "particle" and field == "variance":
                    close_var(member.variance, want.members[name].variance, bound,
                              "particle.variance")
                elif name == "kalman" and field == "variance":
                    close_var(member.variance, want.members[name].variance, kalman_bound,
                              "kalman.variance")
                else:
                    close(getattr(member, field), getattr(want.members[name], field),
                          f"{name}.{field}")
        pa, pb = a.particle, b.particle
        if a._run[0]:
            for field in ("logit", "weight", "ess"):
                close(getattr(pa, field), getattr(pb, field), f"particle state {field}")
            np.testing.assert_array_equal(pa.resampled, pb.resampled)
        if a._run[1]:
            close(a.kalman.risk, b.kalman.risk, "kalman state risk")
            close(a.kalman.var, b.kalman.var, "kalman state var")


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
    close(got[::2], want[::2], "particle filter alone")
    close_var(got[1], want[1], cancellation(want[0], want[1]), "particle filter alone var")
    for field in ("logit", "weight", "ess"):
        close(getattr(a, field), getattr(b, field), f"particle filter alone {field}")
    np.testing.assert_array_equal(a.resampled, b.resampled)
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
    got = np.empty((3, 1))
    a.update(ids, np.zeros(1), out=got)
    want = np.empty((3, 1))
    reference_particle_update(b, ids, np.zeros(1), want)
    # the weighted particles in logit order: the running weight reaches 0.75 exactly at the
    # third; the quantile is that particle's risk (the next one's in neither implementation)
    logits = np.sort(a.logit[0, :4])
    expected = 1.0 / (1.0 + np.exp(-logits))
    assert np.min(np.abs(np.diff(expected))) > 1e-6  # neighbours differ far beyond rounding
    np.testing.assert_allclose([got[2, 0], want[2, 0]], expected[2], rtol=1e-14)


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


def test_own_exp_is_libms_to_two_ulp() -> None:
    """The vectorised ``exp(-x)`` of the particle weights, over the logits' whole range."""
    x = np.concatenate([np.linspace(-700.0, 700.0, 200001), np.array([0.0, -0.0, 1e-300]),
                        np.random.default_rng(0).normal(0.0, 4.0, 10000)])
    got = np.empty_like(x)
    exp_neg_into(x, got, np.empty_like(x))
    want = np.exp(-x)
    assert np.max(np.abs(got - want) / want) <= 4.5e-16


def sorted_quantile(risk: np.ndarray, w: np.ndarray, level: float) -> float:
    """The numpy version's weighted upper quantile: the first sorted slot whose running
    weight reaches the level."""
    order = np.argsort(risk, kind="stable")
    slot = min(int(np.count_nonzero(np.cumsum(w[order]) < level)), risk.size - 1)
    return float(risk[order[slot]])


def test_weighted_quantile_selection_equals_the_sorted_running_sum() -> None:
    """Random rows, rows with ties, a heavy particle below the mean (every particle a
    candidate), a level beyond the total weight, weights in powers of two hitting the level
    exactly."""
    rng = np.random.default_rng(4)
    key, key_weight = np.empty(64), np.empty(64)
    cases = []
    for _ in range(300):
        k = int(rng.integers(1, 65))
        risk = rng.random(k) ** 3
        if rng.random() < 0.3:
            risk = np.round(risk, 1)  # ties
        w = rng.random(k) ** 4
        cases.append((risk, w / w.sum(), float(rng.choice([0.5, 0.9, 0.99]))))
    heavy = np.linspace(0.1, 0.9, 16)
    w = np.full(16, 0.05 / 15)
    w[0] = 0.95
    cases.append((heavy, w, 0.9))
    cases.append((heavy, np.full(16, 1.0 / 16), 1.0 + 1e-9))
    cases.append((np.linspace(0.1, 0.8, 8), np.array([0.25] * 4 + [0.0] * 4), 0.75))
    for risk, w, level in cases:
        mean = float(w @ risk)
        got = weighted_upper(risk, w, level, mean, key, key_weight)
        assert got == sorted_quantile(risk, w, level), (risk, w, level)


def test_each_estimate_stays_valid_after_the_next_step() -> None:
    est = RiskEstimator(load_default_params(), np.random.default_rng(0))
    scenes = scene_sequence(8, 4, seed=1)
    first = est.update(scenes[0])
    copies = {name: getattr(first, name).copy() for name in ("mean", "variance",
                                                             "upper_quantile")}
    members = {(m, f): getattr(e, f).copy() for m, e in first.members.items()
               for f in ("mean", "variance", "upper_quantile")}
    for scene in scenes[1:]:
        est.update(scene)
    for name, value in copies.items():
        np.testing.assert_array_equal(getattr(first, name), value)
    for (m, f), value in members.items():
        np.testing.assert_array_equal(getattr(first.members[m], f), value)


def test_update_features_takes_any_layout() -> None:
    """Fortran-ordered or strided features give the C-ordered ones' estimate."""
    params = load_default_params()
    a, b = twin(params)
    scene = scene_sequence(6, 1, seed=2)[0]
    raw = a.extractor.extract(check_scene(scene)).copy()
    ids = [f"v{i}" for i in range(raw.shape[0])]
    got = a.update_features(ids, np.asfortranarray(raw))
    want = b.update_features(ids, raw)
    for name in ("mean", "variance", "upper_quantile"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))

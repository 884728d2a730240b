"""Sequence calibration: maps, stacking, evidence weights, parameters with the new fields."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from rarl_safe.risk import RiskEstimator, RiskParams, load_default_params
from rarl_safe.risk.calibration import apply_map, calibrate
from rarl_safe.risk.config import ParticleFilterConfig
from rarl_safe.risk.estimate import ModelEstimate
from rarl_safe.risk.offline.sequence_calibration import brier_of, fit_map, stack_weights
from rarl_safe.risk.particle import ParticleFilter
from tests.risk.helpers import ToyScene, synthetic_params


def test_platt_map_fixes_overconfidence() -> None:
    rng = np.random.default_rng(0)
    true = rng.beta(0.5, 8.0, 20000)
    y = (rng.random(true.size) < true).astype(float)
    overconfident = 1.0 / (1.0 + np.exp(-3.0 * np.log(true / (1.0 - true))))
    a, b = fit_map(overconfident, y)
    assert a == pytest.approx(1.0 / 3.0, abs=0.05)
    assert brier_of(apply_map(overconfident, a, b), y) < brier_of(overconfident, y)


def test_calibrate_maps_quantiles_monotonically() -> None:
    est = ModelEstimate(mean=np.array([0.1, 0.5]), variance=np.array([0.01, 0.02]),
                        upper_quantile=np.array([0.3, 0.9]))
    out = calibrate(est, 0.5, -1.0)
    assert (out.upper_quantile >= out.mean).all() and (np.diff(out.mean) > 0).all()
    assert calibrate(est, 1.0, 0.0) is est


def test_stacking_picks_the_informative_member() -> None:
    rng = np.random.default_rng(1)
    p = rng.random(5000)
    y = (rng.random(p.size) < p).astype(float)
    members = np.stack([np.full(p.size, y.mean()), p, rng.random(p.size)], axis=1)
    w = stack_weights(members, y)
    assert w.sum() == pytest.approx(1.0) and w[1] > 0.9


def test_zero_evidence_weight_ignores_the_likelihood() -> None:
    cfg = ParticleFilterConfig(n_particles=32)
    pf = ParticleFilter(cfg, 0.2, 0.9, np.random.default_rng(0), evidence_weight=0.0)
    for _ in range(5):
        pf.update(["a"], np.array([5.0]))
    np.testing.assert_allclose(pf.weight, 1.0 / 32)
    with pytest.raises(ValueError, match="evidence_weight"):
        ParticleFilter(cfg, 0.2, 0.9, np.random.default_rng(0), evidence_weight=-1.0)


def test_params_roundtrip_and_old_files() -> None:
    params = replace(synthetic_params(), particle_evidence_weight=0.1,
                     ensemble_weights=np.array([0.2, 0.3, 0.5]))
    data = json.loads(json.dumps(params.to_json_dict()))
    back = RiskParams.from_json_dict(data)
    assert back.particle_evidence_weight == 0.1
    np.testing.assert_allclose(back.ensemble_weights, [0.2, 0.3, 0.5])
    for key in ("particle_evidence_weight", "kalman_evidence_weight", "member_calibration",
                "ensemble_weights"):
        data.pop(key)
    old = RiskParams.from_json_dict(data)  # files written before these fields existed
    np.testing.assert_allclose(old.ensemble_weights, 1.0 / 3.0)
    bad = params.to_json_dict() | {"ensemble_weights": [-1.0, 1.0, 1.0]}
    with pytest.raises(ValueError, match="ensemble_weights"):
        RiskParams.from_json_dict(bad)


def test_shipped_params_are_sequence_calibrated() -> None:
    params = load_default_params()
    assert params.ensemble_weights.sum() == pytest.approx(1.0)
    est = RiskEstimator(params, np.random.default_rng(0))
    scene = ToyScene(ids=["a", "b"], speed_mps=np.array([20.0, 10.0]),
                     xy_m=np.array([[0.0, 0.0], [12.0, 0.0]]), pairs=np.array([[0, 1]]),
                     gap_m=np.array([7.0]))
    out = est.update(scene)
    assert out.mean[0] > out.mean[1] and np.isfinite(out.variance).all()


def test_ablation_stack_prefers_the_informative_member() -> None:
    from rarl_safe.risk.offline.ablation import fit_stack, mix

    rng = np.random.default_rng(5)
    y = (rng.random(4000) < 0.1).astype(float)
    good = np.clip(0.1 + 0.6 * (y - 0.1) + rng.normal(0.0, 0.05, y.size), 0.0, 1.0)
    noise = rng.random(y.size)
    weights, score = fit_stack([noise, good], y)
    assert weights[1] > 0.9 and abs(sum(weights) - 1.0) < 1e-9
    assert score == pytest.approx(float(np.mean((mix(weights, [noise, good]) - y) ** 2)))
    assert score < float(np.mean((good - y) ** 2)) + 1e-12


def test_calibrated_variance_never_exceeds_the_bound_for_a_probability() -> None:
    # a raw mean on the probability floor (a Kalman estimate clipped to 0) with a map that
    # lifts it: the delta method's slope is ~1e4 there and gave variances above 1000
    est = ModelEstimate(mean=np.array([0.0, 1e-7, 0.3, 1.0]),
                        variance=np.array([0.04, 0.04, 0.01, 0.04]),
                        upper_quantile=np.array([0.3, 0.3, 0.5, 1.0]))
    out = calibrate(est, scale=0.5, bias=0.3)
    bound = out.mean * (1.0 - out.mean)
    assert np.all(out.variance <= bound)
    assert out.variance[0] == pytest.approx(bound[0])  # the cap binds on the floor
    slope = 0.5 * out.mean[2] * (1 - out.mean[2]) / (0.3 * 0.7)
    assert out.variance[2] == pytest.approx(0.01 * slope**2)  # untouched inside the bound


@pytest.mark.parametrize("n", [5, 20])
def test_ensemble_variance_is_that_of_a_distribution_on_the_unit_interval(n: int) -> None:
    from tests.risk.test_fast_path import scene_sequence

    for params in (load_default_params(), replace(synthetic_params(),
                                                  particle_evidence_weight=0.5)):
        estimator = RiskEstimator(params, np.random.default_rng(3))
        for scene in scene_sequence(n, 6, seed=n):
            got = estimator.update(scene)
            assert np.all(got.variance <= got.mean * (1.0 - got.mean) + 1e-15)
            assert np.all(got.variance >= 0.0)

"""Particle filter, Kalman update and ensemble: direction, calibration, resampling, ids, seeds."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.risk import FEATURE_NAMES, ParticleFilterConfig, RiskConfig, RiskEstimator
from rarl_safe.risk.offline.metrics import ece
from rarl_safe.risk.particle import (
    ParticleFilter,
    mixture_log_likelihood,
    sigmoid,
    systematic_resample,
)
from tests.risk.helpers import ToyScene, synthetic_params

PARAMS = synthetic_params()


def make_filter(seed: int = 0, prior: float = 0.2) -> ParticleFilter:
    return ParticleFilter(ParticleFilterConfig(), prior, 0.9, np.random.default_rng(seed))


def test_mixture_likelihood_is_stable_and_exact() -> None:
    r = np.array([1e-6, 0.3, 0.5, 1.0 - 1e-6])[:, None]
    lr = np.array([-30.0, -2.0, 0.0, 2.0, 30.0])[None, :]
    got = mixture_log_likelihood(r, lr)
    assert np.isfinite(got).all()
    np.testing.assert_allclose(got, np.log(1.0 + r * (np.exp(lr) - 1.0)), rtol=1e-10)


def test_posterior_moves_with_the_evidence() -> None:
    pf = make_filter()
    ids = ["up", "down", "flat"]
    means = [pf.update(ids, np.array([1.5, -1.5, 0.0])).mean for _ in range(30)]
    assert means[-1][0] > 0.8 and means[-1][1] < 0.1
    assert means[-1][0] > means[0][0] > 0.2 > means[0][1] > means[-1][1]
    assert means[-1][2] == pytest.approx(0.2, abs=0.08)  # no evidence: stays near the prior


def test_systematic_resampling() -> None:
    rng = np.random.default_rng(0)
    k = 8
    uniform = np.full((1, k), 1.0 / k)
    np.testing.assert_array_equal(systematic_resample(uniform, rng)[0], np.arange(k))
    spike = np.zeros((1, k))
    spike[0, 5] = 1.0
    np.testing.assert_array_equal(systematic_resample(spike, rng)[0], np.full(k, 5))
    w = rng.dirichlet(np.ones(k), size=50)
    counts = np.stack([np.bincount(row, minlength=k) for row in systematic_resample(w, rng)])
    assert (counts >= np.floor(k * w)).all() and (counts <= np.ceil(k * w)).all()


def test_resampling_is_triggered_by_ess() -> None:
    pf = make_filter()
    k = pf.cfg.n_particles
    pf.update(["a", "b"], np.array([0.0, 0.0]))
    assert not pf.resampled.any()
    assert pf.ess == pytest.approx(np.full(2, float(k)))
    for _ in range(10):  # strong evidence for b: its weights concentrate until it resamples
        pf.update(["a", "b"], np.array([0.0, 25.0]))
        if pf.resampled[1]:
            break
    assert list(pf.resampled) == [False, True]
    assert pf.ess[1] < k / 2 and pf.ess[0] > k - 1
    np.testing.assert_allclose(pf.weight[1], 1.0 / k)


def test_degenerate_and_extreme_input_gives_no_nan() -> None:
    pf = make_filter()
    pf.update(["a", "b"], np.zeros(2))
    pf.weight[0] = 0.0  # all weights lost
    est = pf.update(["a", "b"], np.array([1e300, -1e300]))
    for arr in (est.mean, est.variance, est.upper_quantile, pf.weight, pf.logit):
        assert np.isfinite(arr).all()
    assert 0.0 < est.mean[1] < est.mean[0] < 1.0
    empty = pf.update([], np.zeros(0))
    assert empty.mean.shape == (0,)


def test_state_follows_ids_across_appear_and_vanish() -> None:
    pf = make_filter()
    for _ in range(20):
        pf.update(["a", "b", "c"], np.array([2.0, -2.0, 0.0]))
    before = dict(zip(pf.ids, pf.latent_estimate().mean, strict=True))
    est = pf.update(["new", "a", "b"], np.zeros(3))  # c vanished, new appeared, order changed
    assert pf.ids == ("new", "a", "b")
    assert est.mean[1] == pytest.approx(before["a"], abs=0.05)
    assert est.mean[2] == pytest.approx(before["b"], abs=0.05)
    assert est.mean[0] == pytest.approx(0.2, abs=0.05)
    est = pf.update(["c"], np.zeros(1))  # c comes back: it starts afresh from the prior
    assert est.mean[0] == pytest.approx(0.2, abs=0.05)


def test_filter_is_calibrated_on_data_with_known_risk() -> None:
    """Simulate the filter's own generative model (logit walk; each step the features come
    from the conflict class with probability r; two Gaussian classes one unit apart). The
    reported conflict probability must be calibrated against the classes drawn, and the latent
    posterior mean against the true risk, and beat the prior."""
    rng = np.random.default_rng(11)
    cfg = ParticleFilterConfig(n_particles=128)
    prior = 0.2
    pf = ParticleFilter(cfg, prior, 0.9, np.random.default_rng(5))
    vehicles, steps, sep = 500, 60, 1.0
    ids = [f"v{i}" for i in range(vehicles)]
    z = pf.prior_logit + pf.prior_logit_std * rng.standard_normal(vehicles)
    truths, preds, latents, labels = [], [], [], []
    for _ in range(steps):
        z = np.clip(z + cfg.mean_reversion * (pf.prior_logit - z)
                    + cfg.walk_std * rng.standard_normal(vehicles), -8, 8)
        risk = sigmoid(z)
        y = rng.random(vehicles) < risk
        x = rng.standard_normal(vehicles) + sep * y
        log_lr = sep * x - 0.5 * sep**2  # log N(x; sep, 1) / N(x; 0, 1)
        preds.append(pf.update(ids, log_lr).mean)
        latents.append(pf.latent_estimate().mean)
        truths.append(risk)
        labels.append(y)
    p, y = np.concatenate(preds), np.concatenate(labels)
    latent, r = np.concatenate(latents), np.concatenate(truths)
    assert ece(p, y) < 0.02
    assert np.mean((p - y) ** 2) < np.mean((y.mean() - y) ** 2)
    bins = np.minimum((latent * 10).astype(int), 9)
    for b in np.unique(bins):
        if (bins == b).sum() > 500:
            assert r[bins == b].mean() == pytest.approx(latent[bins == b].mean(), abs=0.02)
    assert np.mean((latent - r) ** 2) < 0.8 * np.mean((r.mean() - r) ** 2)  # measured 0.74


def scene_sequence(steps: int) -> list[ToyScene]:
    out = []
    for t in range(steps):
        gap = 40.0 - 1.5 * t
        out.append(ToyScene(ids=["lead", "av", f"h{t % 3}"],
                            speed_mps=np.array([10.0, 20.0, 15.0]),
                            xy_m=np.array([[gap + 5.0, 0.0], [0.0, 0.0], [-30.0, 0.0]]),
                            pairs=np.array([[1, 0], [2, 1]]), gap_m=np.array([gap, 25.0]),
                            accel_mps2=np.array([0.0, -1.0, 0.5]),
                            controlled=np.array([False, True, False])))
    return out


def test_estimator_is_seeded_and_deterministic() -> None:
    runs = []
    for seed in (7, 7, 8):
        est = RiskEstimator(PARAMS, np.random.default_rng(seed))
        runs.append([est.update(scene) for scene in scene_sequence(20)])
    for a, b in zip(runs[0], runs[1], strict=True):
        assert a.ids == b.ids
        for name in ("mean", "variance", "upper_quantile"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert any(not np.array_equal(a.mean, c.mean) for a, c in zip(runs[0], runs[2], strict=True))


def test_estimator_outputs_and_closing_gap_raises_risk() -> None:
    est = RiskEstimator(PARAMS, np.random.default_rng(0))
    results = [est.update(scene) for scene in scene_sequence(20)]
    first, last = results[0], results[-1]
    av = last.ids.index("av")
    assert last.mean[av] > first.mean[first.ids.index("av")]
    for res in results:
        assert set(res.members) == {"particle", "kalman", "logistic"}
        for arr in (res.mean, res.variance, res.upper_quantile):
            assert np.isfinite(arr).all() and (arr >= 0).all() and (arr <= 1).all()
        assert (res.upper_quantile >= res.mean - 1e-12).all()
        np.testing.assert_array_equal(res.for_shield(), res.upper_quantile)
    mean_cfg = RiskConfig.from_dict({"ensemble": {"shield_statistic": "mean"}})
    res = RiskEstimator(PARAMS, np.random.default_rng(0), mean_cfg).update(scene_sequence(1)[0])
    np.testing.assert_array_equal(res.for_shield(), res.mean)


def test_feature_input_errors_name_the_entry() -> None:
    est = RiskEstimator(PARAMS, np.random.default_rng(0))
    bad = np.zeros((2, len(FEATURE_NAMES)))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"features\[1, 2\] = nan \(vehicle 'b', feature "
                                         r"'drac_mps2'\)"):
        est.update_features(["a", "b"], bad)
    with pytest.raises(ValueError, match=r"features must have shape \(2, 8\)"):
        est.update_features(["a", "b"], np.zeros((2, 3)))

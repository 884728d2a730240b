"""The estimator's one compiled step equals the members' own update functions composed:
the projection's columns, the particle filter, ``KalmanRisk.update``, ``logistic_estimate``,
``calibrate`` and ``combine_weighted`` (to rounding)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from rarl_safe.risk import RiskConfig, RiskEstimator, RiskParams, load_default_params
from rarl_safe.risk.calibration import calibrate
from rarl_safe.risk.config import EnsembleConfig
from rarl_safe.risk.estimate import ModelEstimate, combine_weighted
from rarl_safe.risk.fused import KALMAN, PF, Projection
from rarl_safe.risk.kalman import KalmanRisk
from rarl_safe.risk.logistic import logistic_estimate, with_intercept
from rarl_safe.risk.particle import ParticleFilter, weighted_summary
from tests.risk.helpers import synthetic_params
from tests.risk.reference_estimator import reference_particle_update


def test_projection_columns_are_the_members_linear_terms() -> None:
    params = load_default_params()
    rng = np.random.default_rng(0)
    raw = np.abs(rng.normal(0.0, 5.0, (30, params.feature_mean.shape[0])))
    kalman = KalmanRisk(RiskConfig().kalman, params, 0.9)
    proj = Projection(params, kalman.weighted_slope, kalman.offset)
    z = params.standardise(raw)
    projected = with_intercept(z) @ proj.matrix
    np.testing.assert_allclose(projected[:, PF], params.log_likelihood_ratio(z), rtol=1e-12,
                               atol=1e-12)
    tables = proj.tables()
    width = proj.matrix.shape[0]
    np.testing.assert_array_equal(tables[:width], proj.matrix)
    np.testing.assert_array_equal(tables[width, 1:width], params.feature_mean)
    np.testing.assert_array_equal(tables[width + 1, 1:width], params.feature_std)


def test_update_projected_equals_the_kalman_update() -> None:
    params = load_default_params()
    rng = np.random.default_rng(0)
    raw = np.abs(rng.normal(0.0, 5.0, (30, params.feature_mean.shape[0])))
    cfg = RiskConfig()
    slow, fast = (KalmanRisk(cfg.kalman, params, 0.9) for _ in range(2))
    proj = Projection(params, fast.weighted_slope, fast.offset)
    z = params.standardise(raw)
    projected = with_intercept(z) @ proj.matrix
    ids = [f"v{i}" for i in range(30)]
    for step in range(5):  # the state carries over (and vehicles change at step 3)
        if step == 3:
            ids = [*ids[2:], "new"]
        a = slow.update(ids, z[:len(ids)])
        b = fast.update_projected(ids, projected[:len(ids), KALMAN])
        for name in ("mean", "variance", "upper_quantile"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-12,
                                       atol=1e-15)


def composed_step(params: RiskParams, cfg: RiskConfig, steps: int) -> None:
    """The estimator against the members' functions composed, on features drawn around the
    training mean (posteriors away from 0 and 1, where every statistic is well conditioned),
    with vehicles arriving and leaving."""
    rng = np.random.default_rng(1)
    est = RiskEstimator(params, np.random.default_rng(5), cfg)
    quantile = cfg.ensemble.quantile
    pf = ParticleFilter(cfg.particle, params.base_rate, quantile, np.random.default_rng(5),
                        params.particle_evidence_weight)
    kf = KalmanRisk(cfg.kalman, params, quantile)
    maps = np.asarray(params.member_calibration, dtype=float)
    ids = [f"v{i}" for i in range(12)]
    for step in range(steps):
        if step % 4 == 3:
            ids = [*ids[1:], f"new{step}"]
        raw = np.abs(params.feature_mean + params.feature_std * rng.normal(0.0, 1.0, (12, 8)))
        got = est.update_features(ids, raw)
        z = params.standardise(raw)
        pf_out = np.empty((3, len(ids)))
        reference_particle_update(pf, ids, params.log_likelihood_ratio(z), pf_out)
        members: list[ModelEstimate | None] = [
            ModelEstimate(mean=pf_out[0], variance=pf_out[1], upper_quantile=pf_out[2]),
            kf.update(ids, z), logistic_estimate(params, z, quantile)]
        members = [None if not est._run[k] or m is None else calibrate(m, *maps[k])
                   for k, m in enumerate(members)]
        want = combine_weighted(tuple(ids), members, est._weights, cfg.ensemble)
        for name in ("mean", "variance", "upper_quantile"):
            np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=1e-12,
                                       atol=1e-15)
        assert got.members.keys() == want.members.keys()
        for key, member in want.members.items():
            for name in ("mean", "variance", "upper_quantile"):
                np.testing.assert_allclose(getattr(got.members[key], name),
                                           getattr(member, name), rtol=1e-12, atol=1e-15,
                                           err_msg=f"{key}.{name}")


@pytest.mark.parametrize("which", ["shipped", "synthetic-evidence", "weighted-only"])
def test_estimator_step_equals_the_members_composed(which: str) -> None:
    params, cfg = load_default_params(), RiskConfig()
    if which == "synthetic-evidence":
        params = replace(synthetic_params(), particle_evidence_weight=0.5,
                         member_calibration=np.array([[0.55, -2.66], [1.0, 0.0],
                                                      [0.27, -3.3]]))
    if which == "weighted-only":
        cfg = RiskConfig(ensemble=EnsembleConfig(update_unweighted_members=False))
    composed_step(params, cfg, 12)


def test_weighted_summary_quantile_is_the_weighted_order_statistic() -> None:
    logit = np.array([[0.0, -1.0, 2.0, 1.0], [3.0, 3.0, -2.0, 0.5]])
    weight = np.array([[0.1, 0.2, 0.3, 0.4], [0.25, 0.25, 0.25, 0.25]])
    est = weighted_summary(logit, weight, 0.5)
    # row 0 in logit order: -1 (0.2), 0 (0.1), 1 (0.4: cumulative 0.7 >= 0.5), 2
    # row 1: -2, 0.5 (cumulative 0.5, not below 0.5), 3, 3
    np.testing.assert_allclose(est.upper_quantile, 1.0 / (1.0 + np.exp(-np.array([1.0, 0.5]))))
    r = 1.0 / (1.0 + np.exp(-logit))
    np.testing.assert_allclose(est.mean, (weight * r).sum(axis=1))

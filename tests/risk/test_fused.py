"""The estimator's fused per-step arithmetic equals the members' own update functions."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.risk import EnsembleConfig, RiskConfig, load_default_params
from rarl_safe.risk.calibration import calibrate
from rarl_safe.risk.estimate import ModelEstimate, combine_weighted, normal_quantile
from rarl_safe.risk.fused import KALMAN, LOGISTIC, PF, MemberMaps, Projection, logistic_member
from rarl_safe.risk.kalman import KalmanRisk
from rarl_safe.risk.logistic import logistic_estimate
from rarl_safe.risk.particle import weighted_summary


def test_projection_kalman_and_logistic_match_the_members() -> None:
    params = load_default_params()
    rng = np.random.default_rng(0)
    raw = np.abs(rng.normal(0.0, 5.0, (30, params.feature_mean.shape[0])))
    cfg = RiskConfig()
    slow, fast = (KalmanRisk(cfg.kalman, params, 0.9) for _ in range(2))
    proj = Projection(params, fast.weighted_slope, fast.offset)
    z = params.standardise(raw)
    design = proj.design(raw)
    np.testing.assert_allclose(design[:, 1:], z, rtol=0, atol=0)
    projected = proj.apply(design)
    np.testing.assert_allclose(projected[:, PF], params.log_likelihood_ratio(z), rtol=1e-12,
                               atol=1e-12)
    ids = [f"v{i}" for i in range(30)]
    for step in range(5):  # the state carries over (and vehicles change at step 3)
        if step == 3:
            ids = [*ids[2:], "new"]
        a = slow.update(ids, z[:len(ids)])
        b = fast.update_projected(ids, projected[:len(ids), KALMAN])
        for name in ("mean", "variance", "upper_quantile"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-12,
                                       atol=1e-15)
    want = logistic_estimate(params, z, 0.9)
    got = logistic_member(projected, design, normal_quantile(0.9))
    assert projected[:, LOGISTIC].shape == (30,)
    for name in ("mean", "variance", "upper_quantile"):
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=1e-12,
                                   atol=1e-15)


def test_member_maps_equal_calibrate_one_by_one() -> None:
    rng = np.random.default_rng(1)
    maps = np.array([[0.55, -2.66], [1.0, 0.0], [0.27, -3.3]])
    members: list[ModelEstimate | None] = []
    for _ in range(3):
        mean = rng.uniform(0.0, 1.0, 12)
        members.append(ModelEstimate(mean=mean, variance=rng.uniform(0.0, 0.01, 12),
                                     upper_quantile=np.minimum(mean + 0.1, 1.0)))
    got = MemberMaps(maps, [True, True, True]).apply(members)
    for k, est in enumerate(members):
        assert est is not None
        want = calibrate(est, float(maps[k, 0]), float(maps[k, 1]))
        out = got[k]
        assert out is not None
        for name in ("mean", "variance", "upper_quantile"):
            np.testing.assert_array_equal(getattr(out, name), getattr(want, name))


def test_weighted_summary_quantile_is_the_weighted_order_statistic() -> None:
    logit = np.array([[0.0, -1.0, 2.0, 1.0], [3.0, 3.0, -2.0, 0.5]])
    weight = np.array([[0.1, 0.2, 0.3, 0.4], [0.25, 0.25, 0.25, 0.25]])
    est = weighted_summary(logit, weight, 0.5)
    # row 0 in logit order: -1 (0.2), 0 (0.1), 1 (0.4: cumulative 0.7 >= 0.5), 2
    # row 1: -2, 0.5 (cumulative 0.5, not below 0.5), 3, 3
    np.testing.assert_allclose(est.upper_quantile, 1.0 / (1.0 + np.exp(-np.array([1.0, 0.5]))))
    r = 1.0 / (1.0 + np.exp(-logit))
    np.testing.assert_allclose(est.mean, (weight * r).sum(axis=1))


@pytest.mark.parametrize("maps, run", [
    ([[0.55, -2.66], [0.27, -3.3], [1.0, 0.0]], [True, True, True]),  # mapped rows 0, 1
    ([[0.55, -2.66], [1.0, 0.0], [0.27, -3.3]], [True, True, True]),  # rows 0, 2: no view
    ([[0.55, -2.66], [0.27, -3.3], [1.0, 0.0]], [False, True, True]),  # one member not run
    ([[1.0, 0.0], [1.0, 0.0], [1.0, 0.0]], [True, True, True]),  # nothing mapped
])
def test_calibrate_and_combine_in_place_equals_apply_then_combine(
        maps: list[list[float]], run: list[bool]) -> None:
    rng = np.random.default_rng(2)
    n = 9
    table = np.asarray(maps)
    weights = np.array([0.2, 0.5, 0.3])
    stacked = np.zeros((3, 3, n))
    members: list[ModelEstimate | None] = [None, None, None]
    for k in range(3):
        if run[k]:
            stacked[k, 0] = rng.uniform(0.0, 1.0, n)
            stacked[k, 1] = rng.uniform(0.0, 0.01, n)
            stacked[k, 2] = np.minimum(stacked[k, 0] + 0.1, 1.0)
            members[k] = ModelEstimate(mean=stacked[k, 0], variance=stacked[k, 1],
                                       upper_quantile=stacked[k, 2])
    copies = [None if m is None else ModelEstimate(m.mean.copy(), m.variance.copy(),
                                                   m.upper_quantile.copy()) for m in members]
    ids = tuple(f"v{i}" for i in range(n))
    maps_ = MemberMaps(table, run)
    want = combine_weighted(ids, maps_.apply(copies), weights, EnsembleConfig())
    got = maps_.calibrate_and_combine(ids, stacked, members, weights, EnsembleConfig())
    for name in ("mean", "variance", "upper_quantile"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    assert got.members.keys() == want.members.keys()
    for key, est in want.members.items():
        for name in ("mean", "variance", "upper_quantile"):
            np.testing.assert_array_equal(getattr(got.members[key], name), getattr(est, name))

"""The Kalman member's estimate is the Gaussian posterior censored to [0, 1]: its mean and
variance (``kernels.estimator.censored_unit_moments``) against quadrature and Monte Carlo,
and what the member reports (docs/risk.md, "Kalman update")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

from rarl_safe.risk import RiskConfig, load_default_params
from rarl_safe.risk.kalman import KalmanRisk
from rarl_safe.risk.kernels.estimator import censored_moments, censored_unit_moments

CASES = [(0.0, 0.04), (0.3, 0.01), (0.5, 1e-6), (0.97, 0.02), (1.0, 0.05), (-0.2, 0.01),
         (1.4, 0.3), (-3.0, 0.5), (0.5, 25.0), (0.001, 1e-4), (0.2, 1e-10)]


def _quadrature(m: float, v: float) -> tuple[float, float]:
    """E[Y], Var[Y] of Y = clip(X, 0, 1) by integrating the normal density over (0, 1) plus
    the two point masses (independent of the closed form)."""
    s = math.sqrt(v)
    dist = stats.norm(m, s)
    above = dist.sf(1.0)
    lo, hi = max(0.0, m - 12.0 * s), min(1.0, m + 12.0 * s)  # where the density lives
    first, second = above, above
    if lo < hi:
        points = [m] if lo < m < hi else None
        first += integrate.quad(lambda x: x * dist.pdf(x), lo, hi, points=points,
                                epsabs=1e-14, epsrel=1e-12, limit=200)[0]
        second += integrate.quad(lambda x: x * x * dist.pdf(x), lo, hi, points=points,
                                 epsabs=1e-14, epsrel=1e-12, limit=200)[0]
    return first, second - first * first


@pytest.mark.parametrize(("m", "v"), CASES)
def test_censored_moments_match_quadrature(m: float, v: float) -> None:
    mean, var = censored_unit_moments(m, v)
    q_mean, q_var = _quadrature(m, v)
    assert mean == pytest.approx(q_mean, rel=1e-9, abs=1e-12)
    assert var == pytest.approx(q_var, rel=1e-6, abs=1e-12)
    assert 0.0 <= mean <= 1.0
    assert 0.0 <= var <= mean * (1.0 - mean) + 1e-15  # Bhatia-Davis


@pytest.mark.parametrize(("m", "v"), [(0.0, 0.04), (0.6, 0.09), (-0.1, 0.02), (1.2, 0.5)])
def test_censored_moments_match_monte_carlo(m: float, v: float) -> None:
    n = 400_000
    y = np.clip(np.random.default_rng(7).normal(m, math.sqrt(v), n), 0.0, 1.0)
    mean, var = censored_unit_moments(m, v)
    assert abs(mean - y.mean()) < 4.0 * y.std() / math.sqrt(n)
    # the sample variance's standard error from the fourth central moment
    se_var = math.sqrt(max(np.mean((y - y.mean()) ** 4) - y.var() ** 2, 0.0) / n)
    assert abs(var - y.var()) < 4.0 * se_var + 1e-12


def test_degenerate_and_far_cases() -> None:
    assert censored_unit_moments(0.3, 0.0) == (0.3, 0.0)
    assert censored_unit_moments(-2.0, 0.0) == (0.0, 0.0)
    assert censored_unit_moments(7.0, 0.0) == (1.0, 0.0)
    mean, var = censored_unit_moments(-40.0, 1e-4)  # all the mass at 0: rounding absorbed
    assert (mean, var) == pytest.approx((0.0, 0.0), abs=1e-12)
    mean, var = censored_unit_moments(40.0, 1e-4)
    assert mean == pytest.approx(1.0, abs=1e-12) and var == pytest.approx(0.0, abs=1e-12)
    nan_mean, nan_var = censored_unit_moments(float("nan"), 0.1)
    assert math.isnan(nan_mean) and math.isnan(nan_var)
    # the mean increases with m at a fixed variance (the member's ranking is kept)
    ms = np.linspace(-1.0, 2.0, 301)
    means, variances = np.empty_like(ms), np.empty_like(ms)
    censored_moments(ms, np.full_like(ms, 0.02), means, variances)
    assert np.all(np.diff(means) > 0.0)
    # symmetric under Y -> 1 - Y
    for m, v in CASES:
        a, b = censored_unit_moments(m, v), censored_unit_moments(1.0 - m, v)
        assert a[0] == pytest.approx(1.0 - b[0], abs=1e-12)
        assert a[1] == pytest.approx(b[1], rel=1e-9, abs=1e-14)


def test_kalman_member_reports_one_distribution_on_the_unit_interval() -> None:
    """Mean, variance and quantile of the member are those of the censored posterior: the
    variance never exceeds mean (1 - mean), also where the state sits on a bound, and
    both update paths agree."""
    params = load_default_params()
    cfg = RiskConfig()
    rng = np.random.default_rng(3)
    slow, fast = KalmanRisk(cfg.kalman, params, 0.9), KalmanRisk(cfg.kalman, params, 0.9)
    ids = [f"v{i}" for i in range(40)]
    for _ in range(30):
        z = rng.normal(0.0, 2.0, (40, params.feature_mean.size))
        z[:10] = params.class_means[0] - 3.0 * (params.class_means[1] - params.class_means[0])
        z[10:15] = params.class_means[1] + 3.0 * (params.class_means[1] - params.class_means[0])
        prior_risk, prior_var = slow.state(ids)
        prior = prior_risk + cfg.kalman.mean_reversion * (params.base_rate - prior_risk)
        post_var = 1.0 / (1.0 / (prior_var + cfg.kalman.process_var) + slow.information)
        post = prior + post_var * ((z - slow.offset - prior[:, None] * slow.slope)
                                   @ slow.weighted_slope)
        a = slow.update(ids, z)
        b = fast.update_projected(ids, (z - fast.offset) @ fast.weighted_slope)
        np.testing.assert_allclose(a.mean, b.mean, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(a.variance, b.variance, rtol=1e-10, atol=1e-15)
        np.testing.assert_allclose(a.upper_quantile, b.upper_quantile, rtol=1e-12, atol=1e-15)
        assert np.all(a.variance <= a.mean * (1.0 - a.mean) + 1e-15)
        assert np.all((a.mean >= 0.0) & (a.mean <= 1.0))
        for i in (0, 12, 20):  # the censored moments of the unclipped Gaussian posterior
            assert (a.mean[i], a.variance[i]) == pytest.approx(
                _quadrature(float(post[i]), float(post_var[i])), rel=1e-6, abs=1e-12)
        np.testing.assert_array_equal(slow.risk, np.clip(post, 0.0, 1.0))  # the state
    assert np.any(slow.risk == 0.0)  # the clipped cases were exercised

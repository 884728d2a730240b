"""Cross-check of the shield's required gap against ad-rss (rarl_safe.verify.rss)."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import ShieldConfig
from rarl_safe.verify.rss import RssParams, cross_check, rss_params, rss_safe_distance_m
from rarl_safe.verify.unchecked import unchecked_config

pytest.importorskip("ad_rss")


def test_binding_computes_the_rss_formula_and_reports_bad_input() -> None:
    p = RssParams(0.5, 2.5, 6.0, 8.0, 100.0, 0.0)
    v, u = 25.0, 20.0
    v_resp = v + 0.5 * 2.5
    want = v * 0.5 + 0.5 * 2.5 * 0.25 + v_resp**2 / 12.0 - u**2 / 16.0
    assert rss_safe_distance_m(v, u, p) == pytest.approx(want, rel=1e-6)
    with pytest.raises(ValueError, match="returns False"):
        rss_safe_distance_m(float("nan"), u, p)


def test_shield_gap_covers_rss_at_every_risk_for_the_default_config() -> None:
    report = cross_check(ShieldConfig(), np.random.default_rng(0), grid_points=7, random_samples=40)
    assert report["violations"] == 0, report
    for mapping, rows in report["mappings"].items():
        assert [row["risk"] for row in rows] == [0.0, 0.25, 0.5, 0.75, 1.0]
        for row in rows:
            assert row["min_margin_m"] >= -1e-6, (mapping, row)
    # In the "response" mapping RSS computes the shield's own formula (tau v inside the max):
    # the smallest margin is zero, which checks the formula independently.
    assert min(r["min_margin_m"] for r in report["mappings"]["response"]) == pytest.approx(
        0.0, abs=1e-6
    )


def test_cross_check_detects_a_gap_below_rss() -> None:
    """A response time of dt/2 and a 1 cm standstill gap do not cover RSS's response phase."""
    cfg = unchecked_config(risk={"response_time_s": (0.05, 1.5), "standstill_gap_m": (0.01, 5.0)})
    report = cross_check(
        cfg, np.random.default_rng(0), grid_points=5, random_samples=10, risks=(0.0,)
    )
    assert report["violations"] > 0
    assert report["mappings"]["actuation"][0]["min_margin_m"] < 0.0


def test_mapping_parameters() -> None:
    cfg = ShieldConfig()
    act = rss_params(cfg, 0.5, "actuation")
    assert (act.response_time_s, act.accel_max_mps2, act.brake_min_mps2, act.brake_max_mps2) == (
        cfg.dt_s,
        cfg.accel_max_mps2,
        cfg.brake_mps2,
        cfg.leader_brake,
    )
    resp = rss_params(cfg, 1.0, "response")
    assert resp.response_time_s == pytest.approx(1.5) and resp.min_distance_m == pytest.approx(5.0)
    with pytest.raises(ValueError, match="unknown mapping"):
        rss_params(cfg, 0.0, "other")

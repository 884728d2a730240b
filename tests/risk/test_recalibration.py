"""The real-data recalibration: the isotonic map (pool adjacent violators, made strictly
increasing), its application to an estimate, its file, and the leave-one-recording-out
evaluation (``rarl_safe/risk/recalibration.py``, ``offline/real_calibration.py``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rarl_safe.risk.estimate import ModelEstimate, RiskEstimate
from rarl_safe.risk.offline.metrics import auroc, brier
from rarl_safe.risk.offline.real_calibration import leave_one_out
from rarl_safe.risk.recalibration import MonotoneMap, isotonic_map, load_real_calibration


def _pav_reference(p: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Textbook pool adjacent violators (non-decreasing fit at each sorted sample)."""
    order = np.argsort(p, kind="stable")
    values: list[float] = []
    weights: list[float] = []
    for v in y[order]:
        values.append(float(v))
        weights.append(1.0)
        while len(values) > 1 and values[-2] >= values[-1]:
            w = weights[-2] + weights[-1]
            values[-2] = (values[-2] * weights[-2] + values[-1] * weights[-1]) / w
            weights[-2] = w
            values.pop()
            weights.pop()
    return np.repeat(values, np.asarray(weights, dtype=int))


def test_isotonic_map_is_strictly_increasing_and_calibrates() -> None:
    rng = np.random.default_rng(0)
    p = rng.beta(0.5, 20.0, 5000)  # SUMO-like: low predictions ...
    y = (rng.random(5000) < np.minimum(8.0 * p, 1.0)).astype(float)  # ... of a higher rate
    m = isotonic_map(p, y)
    assert np.all(np.diff(m.knots_x) > 0) and np.all(np.diff(m.knots_y) > 0)
    assert m.knots_x[0] == 0.0 and m.knots_x[-1] == 1.0 and m.n_samples == 5000
    q = m(p)
    assert auroc(q, y) == pytest.approx(auroc(p, y), abs=2e-3)  # ranking kept but the ends
    assert brier(q, y) < brier(p, y)
    assert q.mean() == pytest.approx(y.mean(), rel=0.05)  # calibration in the large
    # the knots are the blocks of the classic PAV fit (merged where it does not increase)
    ref = _pav_reference(p, y)
    for x, v in zip(m.knots_x[1:-1], m.knots_y[1:-1], strict=True):
        assert np.any(np.isclose(ref, v)), (x, v)
    fine = np.linspace(0.0, 1.0, 2001)
    assert np.all(np.diff(m(fine)) > 0)  # strictly increasing everywhere


def test_apply_maps_the_mean_and_shifts_the_spread_on_the_logit_scale() -> None:
    m = MonotoneMap(np.array([0.0, 0.01, 0.05, 1.0]), np.array([0.0, 0.05, 0.2, 1.0]))
    member = ModelEstimate(np.array([0.005]), np.array([1e-4]), np.array([0.02]))
    est = RiskEstimate(ids=("a", "b", "c"), mean=np.array([0.005, 0.03, 0.5]),
                       variance=np.array([1e-6, 0.02, 0.01]),
                       upper_quantile=np.array([0.008, 0.06, 0.7]),
                       members={"kalman": member}, shield_statistic="upper_quantile")
    out = m.apply(est)
    np.testing.assert_allclose(out.mean, [0.025, 0.125, 0.2 + 0.8 * 0.45 / 0.95])

    def logit(p: np.ndarray) -> np.ndarray:
        return np.log(p / (1.0 - p))

    # the quantile moves by the mean's logit shift: odds ratio to the mean kept
    np.testing.assert_allclose(logit(out.upper_quantile) - logit(out.mean),
                               logit(est.upper_quantile) - logit(est.mean), rtol=1e-9)
    assert np.all(out.upper_quantile >= out.mean)
    assert np.all(np.diff(out.upper_quantile) > 0)  # the quantiles' order kept
    slope = 0.025 * 0.975 / (0.005 * 0.995)  # d sigmoid(logit p + c) / dp at the mean
    assert out.variance[0] == pytest.approx(1e-6 * slope**2)
    assert out.variance[1] == pytest.approx(out.mean[1] * (1 - out.mean[1]))  # capped
    assert out.members["kalman"] is member and out.ids == est.ids
    assert out.for_shield() is out.upper_quantile


def test_map_file_round_trip_and_errors(tmp_path: Path) -> None:
    m = MonotoneMap(np.array([0.0, 0.3, 1.0]), np.array([0.0, 0.6, 1.0]), "test", 12)
    m.save(tmp_path / "m.json")
    back = MonotoneMap.load(tmp_path / "m.json")
    np.testing.assert_array_equal(back.knots_y, m.knots_y)
    assert (back.source, back.n_samples) == ("test", 12)
    with pytest.raises(ValueError,
                       match=r"knots_y must increase strictly: knots_y\[0\] = 0.0, knots_y\[1\]"):
        MonotoneMap(np.array([0.0, 0.3, 1.0]), np.array([0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="knots_x must run from 0 to 1"):
        MonotoneMap(np.array([0.1, 1.0]), np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="unknown keys"):
        MonotoneMap.from_json_dict({"knots_x": [0, 1], "knots_y": [0, 1], "slope": 2})
    shipped = load_real_calibration()  # the shipped file loads and is a valid map
    assert shipped.n_samples > 0 and "isotonic" in shipped.source


def test_leave_one_out_never_fits_on_the_held_out_recording() -> None:
    rng = np.random.default_rng(1)
    scored = {}
    for k, rate in enumerate((0.02, 0.1, 0.3)):
        p = rng.uniform(0.0, 0.05, 400)
        y = (rng.random(400) < rate * p / 0.025).astype(float)
        scored[f"r{k}"] = {"scenario_type": "highway", "labels": y, "ensemble": p,
                           "ttc_baseline": (p > 0.04).astype(float)}
    report = leave_one_out(scored)
    for name, rec in report["recordings"].items():
        assert rec["fitted_on"] == [n for n in scored if n != name]
        others = np.concatenate([scored[n]["labels"] for n in rec["fitted_on"]])
        assert rec["fit_positive_rate"] == pytest.approx(others.mean())
        # the ranking is the raw ensemble's
        assert rec["ensemble_real_calibration"]["auroc"] == pytest.approx(
            rec["ensemble_sim_calibration"]["auroc"], abs=0.02)
    pooled = report["pooled_held_out"]
    assert pooled["samples"] == 1200


def test_replay_calibration_option(tmp_path: Path) -> None:
    """``ReplayConfig.calibration``: "real" (the default) passes the ensemble through the
    shipped map, "sim" leaves it; anything else is refused by name."""
    from rarl_safe.replay import ReplayConfig, replay
    from scenarios.replay import load_recording
    from tests.replay.test_replay_command import crossing

    csv_path, osm = crossing(tmp_path, frames=10)
    table, lane_map, _ = load_recording(csv_path, osm)
    assert ReplayConfig().calibration == "real"
    sim, _, _ = replay(table, lane_map, ReplayConfig(calibration="sim", risk_statistic="mean"))
    real, _, _ = replay(table, lane_map, ReplayConfig(risk_statistic="mean"))
    mapping = load_real_calibration()
    np.testing.assert_allclose(real.risk_mean, mapping(np.asarray(sim.risk_mean)), rtol=1e-12)
    with pytest.raises(ValueError, match=r"calibration must be one of \('sim', 'real'\), got "
                                         r"'tuned'"):
        ReplayConfig(calibration="tuned")


def test_reliability_bins_and_png(tmp_path: Path) -> None:
    from rarl_safe.risk.offline.reliability_plots import BIN_EDGES, binned, reliability_png

    p = np.array([0.0, 0.0005, 0.0015, 0.03, 0.03, 0.7, 1.0])
    y = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0])
    mean_p, rate, count, positive = binned(p, y)
    assert count.sum() == p.size and count.size == len(BIN_EDGES) - 1
    assert count[0] == 2 and positive[0] == 1 and rate[0] == 0.5  # [0, 0.001)
    assert count[-1] == 2 and mean_p[-1] == pytest.approx(0.85)  # [0.5, 1], 1 included
    assert np.isnan(rate[2])  # an empty bin
    pytest.importorskip("matplotlib")
    assert reliability_png(tmp_path / "r.png", "test", y, {"a": p})
    assert (tmp_path / "r.png").read_bytes()[:4] == b"\x89PNG"


def test_label_diagnosis_counts_episodes() -> None:
    from rarl_safe.risk.features import FEATURE_NAMES
    from rarl_safe.risk.offline.real_calibration import label_diagnosis

    y = np.array([0, 1, 1, 0, 0, 1], dtype=float)
    s = {"labels": y, "vehicle": np.array([0, 1, 1, 2, 2, 3]),
         "event_speed_mps": np.array([1.0, 3.0]), "event_ttc_s": np.array([1.2, 0.8]),
         "features": np.tile(y[:, None], (1, len(FEATURE_NAMES)))}
    d = label_diagnosis(s)
    assert d["scored_vehicles"] == 4 and d["vehicles_with_positive_steps"] == 2
    assert d["event_steps"] == 2 and d["event_speed_mps"]["median"] == 2.0
    assert d["feature_auroc"]["barrier_m"] == 1.0

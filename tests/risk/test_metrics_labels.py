"""Metrics against hand-computed values; the future-conflict label; fitting; config; params."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from rarl_safe.risk import FEATURE_NAMES, LabelConfig, RiskConfig, RiskParams, load_default_params
from rarl_safe.risk.logistic import logistic_estimate
from rarl_safe.risk.offline.fit import fit_params
from rarl_safe.risk.offline.labels import (
    conflict_events,
    future_conflict_labels,
    time_to_collision_s,
)
from rarl_safe.risk.offline.metrics import auroc, brier, ece, reliability
from rarl_safe.risk.scene import check_scene
from tests.risk.helpers import ToyScene, synthetic_params, synthetic_training_data


def test_auroc_brier_ece_by_hand() -> None:
    assert auroc([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1]) == pytest.approx(0.75)
    assert auroc([0.5, 0.5, 0.2], [0, 1, 0]) == pytest.approx(0.75)  # the tie counts 1/2
    assert brier([0.1, 0.9, 0.5], [0, 1, 1]) == pytest.approx((0.01 + 0.01 + 0.25) / 3)
    p, y = [0.05, 0.15, 0.15, 0.95], [0, 0, 1, 1]
    # bins: {0.05} rate 0 -> 0.05; {0.15, 0.15} rate 0.5 -> 0.35 (x2); {0.95} rate 1 -> 0.05
    assert ece(p, y) == pytest.approx((0.05 + 2 * 0.35 + 0.05) / 4)
    rel = reliability(p, y, n_bins=10)
    assert rel.count.tolist() == [1, 2, 0, 0, 0, 0, 0, 0, 0, 1]
    assert rel.observed_rate[1] == 0.5 and np.isnan(rel.observed_rate[2])
    assert reliability([1.0], [1]).count[-1] == 1  # 1.0 falls in the last bin
    with pytest.raises(ValueError, match="both labels"):
        auroc([0.1, 0.2], [1, 1])


def test_time_to_collision_and_labels() -> None:
    scene = check_scene(ToyScene(ids=["a", "b", "c"], speed_mps=np.array([20.0, 10.0, 5.0]),
                                 xy_m=np.zeros((3, 2)), pairs=np.array([[0, 1], [1, 2], [2, -1]]),
                                 gap_m=np.array([10.0, 30.0, 1.0])))
    ttc = time_to_collision_s(scene)
    assert ttc[0] == pytest.approx(1.0) and ttc[1] == pytest.approx(6.0) and ttc[2] == np.inf
    cfg = LabelConfig(ttc_threshold_s=1.5, horizon_s=0.3)  # 3 steps of 0.1 s
    steps = 8
    ttc_seq = np.full((steps, 2), np.inf)
    ttc_seq[4, 0] = 1.0
    collided = np.zeros((steps, 2), dtype=bool)
    collided[2, 1] = True
    present = np.ones((steps, 2), dtype=bool)
    present[6:, 1] = False
    labels, valid = future_conflict_labels(conflict_events(ttc_seq, collided, cfg), present,
                                           0.1, cfg)
    assert labels[:, 0].tolist() == [0, 1, 1, 1, 0, 0, 0, 0]  # steps 1..3 see step 4
    assert labels[:, 1].tolist() == [1, 1, 0, 0, 0, 0, 0, 0]
    assert valid[:, 0].tolist() == [True] * 5 + [False] * 3  # horizon censored at the end
    assert valid[:, 1].tolist() == [True] * 5 + [False] * 3


def test_fit_is_calibrated_on_held_out_synthetic_data() -> None:
    rng = np.random.default_rng(2)
    params = synthetic_params(seed=1)
    x, y = synthetic_training_data(rng, n=20000)
    z = params.standardise(x)
    p = logistic_estimate(params, z, 0.9).mean
    assert ece(p, y) < 0.02
    assert auroc(p, y) > 0.85  # the known answer: 4 unit shifts give AUROC ~0.92
    llr_p = 1.0 / (1.0 + np.exp(-(np.log(params.base_rate / (1 - params.base_rate))
                                  + params.log_likelihood_ratio(z))))
    assert ece(llr_p, y) < 0.02
    assert params.llr_scale == pytest.approx(1.0, abs=0.2)  # LDA's model is exact here
    with pytest.raises(ValueError, match=r"labels\[0\] = 2 must be 0 or 1"):
        fit_params(x[:10], np.full(10, 2), FEATURE_NAMES, rng)
    with pytest.raises(ValueError, match="needs samples of both labels"):
        fit_params(x[:50], np.zeros(50, dtype=int), FEATURE_NAMES, rng)


def test_params_json_round_trip(tmp_path: object) -> None:
    from pathlib import Path

    params = synthetic_params()
    path = Path(str(tmp_path)) / "p.json"
    params.save(path)
    again = RiskParams.load(path)
    np.testing.assert_array_equal(again.pooled_covariance, params.pooled_covariance)
    assert again.feature_names == params.feature_names
    data = params.to_json_dict()
    data["extra"] = 1
    with pytest.raises(ValueError, match=r"unknown keys \['extra'\]"):
        RiskParams.from_json_dict(data)


def test_shipped_params_load() -> None:
    params = load_default_params()
    assert params.feature_names == FEATURE_NAMES
    assert 0.0 < params.base_rate < 1.0


def test_config_rejects_unknown_and_bad_values() -> None:
    with pytest.raises(ValueError, match=r"RiskConfig.particle: unknown key\(s\) \['particles'\]"):
        RiskConfig.from_dict({"particle": {"particles": 3}})
    with pytest.raises(ValueError, match="n_particles must be an int >= 2"):
        RiskConfig.from_dict({"particle": {"n_particles": 1}})
    with pytest.raises(ValueError, match="shield_statistic must be one of"):
        RiskConfig.from_dict({"ensemble": {"shield_statistic": "max"}})
    cfg = RiskConfig.from_dict({"labels": {"horizon_s": 2.0}, "dt_s": 0.2})
    assert cfg.labels.horizon_s == 2.0 and cfg.labels.ttc_threshold_s == 1.5


def test_import_is_light() -> None:
    code = ("import sys, rarl_safe.risk\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('torch', 'casadi', 'libsumo', 'traci', 'cvxpy')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"

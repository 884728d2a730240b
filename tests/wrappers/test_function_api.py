"""The plain function API: a Scene in, the safe action out."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.wrappers import shield_action
from rarl_safe.wrappers.function import shield_for

CFG = ShieldConfig(dt_s=0.1, accel_min_mps2=-6.0, accel_max_mps2=2.5)


def scene() -> Scene:
    return Scene(speed_mps=[20.0, 25.0, 24.0], controlled=[False, True, True],
                 pairs=[[1, 0], [2, 1]], gap_m=[55.0, 60.0])


def test_same_answer_as_the_shield_itself() -> None:
    risk = np.array([0.0, 0.3, 0.8])
    out = shield_action(scene(), [0.0, 2.0, 2.0], risk=risk, config=CFG)
    ref = Shield(CFG).filter(scene(), accel_mps2=[0.0, 2.0, 2.0], risk=risk)
    np.testing.assert_allclose(out.accel_mps2, ref.accel_mps2)
    assert out.intervened.tolist() == [False, True, True]
    assert (out.accel_mps2[1:] < 2.0).all() and not out.fallback.any()
    assert shield_for(CFG) is shield_for(CFG)  # one shield (QP workspace) per config


def test_scalar_risk_and_lane_changes() -> None:
    low = shield_action(scene(), [0.0, 2.0, 2.0], risk=0.0, config=CFG)
    high = shield_action(scene(), [0.0, 2.0, 2.0], risk=1.0, config=CFG)
    assert (high.accel_mps2[1:] <= low.accel_mps2[1:] + 1e-9).all()
    out = shield_action(scene(), [0.0, 0.0, 0.0], lane_change=[0, 1, 0], config=CFG)
    assert out.lane_change.tolist() == [0, 0, 0]  # the scene allows no lane change
    with pytest.raises(ValueError, match="risk"):
        shield_action(scene(), [0.0, 0.0, 0.0], risk=[0.0, 2.0, 0.0], config=CFG)

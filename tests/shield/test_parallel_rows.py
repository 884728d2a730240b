"""Parallel rows (same variables, same coefficients) reach the solver once: OSQP stalled on
them at its iteration limit and the shield fell back where the closed form was exact."""

from __future__ import annotations

import numpy as np

from rarl_safe.shield import Scene, Shield, ShieldConfig

CFG = ShieldConfig(dt_s=0.1, accel_min_mps2=-6.0, accel_max_mps2=2.5)
QP_ONLY = ShieldConfig(dt_s=0.1, accel_min_mps2=-6.0, accel_max_mps2=2.5, closed_form=False)


def test_two_obstacles_ahead_of_one_vehicle() -> None:
    # Found by the property test (seed 16628): one vehicle, two stop lines 0.8 m apart.
    scene = Scene([30.26603034], [True], [[0, -1], [0, -1]], [127.91672053, 128.74461359])
    kwargs = {"accel_mps2": [2.59475202], "risk": [0.99089707]}
    exact = Shield(CFG).filter(scene, **kwargs)
    shield = Shield(QP_ONLY)
    qp = shield.filter(scene, **kwargs)
    assert qp.status == "qp" and not qp.fallback.any()
    np.testing.assert_allclose(qp.accel_mps2, exact.accel_mps2, atol=1e-5)
    assert shield.solver.state.A.shape[0] == 1  # one row sent, the tighter one


def test_duplicate_relation_between_controlled_vehicles() -> None:
    scene = Scene([20.0, 18.0], [True, True], [[0, 1], [0, 1]], [30.0, 30.5])
    kwargs = {"accel_mps2": [2.5, -3.0], "risk": [0.2, 0.2]}
    exact = Shield(CFG).filter(scene, **kwargs)
    shield = Shield(QP_ONLY)
    qp = shield.filter(scene, **kwargs)
    assert not qp.fallback.any()
    np.testing.assert_allclose(qp.accel_mps2, exact.accel_mps2, atol=1e-5)
    assert shield.solver.state.A.shape[0] == 2  # the A and B rows of the tighter relation

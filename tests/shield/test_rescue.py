"""The rescue backend: a QP the primary backend fails on goes to a second backend before the
fallback (regression: OSQP hits its iteration limit on this speed-up scene, seed 128 of the
property tests' generator, and the shield used to brake everything in the component)."""

from __future__ import annotations

import numpy as np

from rarl_safe.shield import Shield, ShieldConfig
from tests.shield.test_properties import CFG, SPEEDUP, random_scene


def test_osqp_failure_is_rescued_by_the_second_backend() -> None:
    scene, proposal, risk = random_scene(np.random.default_rng(128), CFG)
    bare = Shield(SPEEDUP, rescue_backend=None).filter(scene, accel_mps2=proposal, risk=risk)
    assert bare.status == "fallback"  # the primary backend alone fails here
    shield = Shield(SPEEDUP)
    got = shield.filter(scene, accel_mps2=proposal, risk=risk)
    reference = Shield(SPEEDUP, backend="clarabel").filter(
        scene, accel_mps2=proposal, risk=risk
    )
    assert got.status == "qp" and shield.qp_rescues == 1
    np.testing.assert_allclose(got.accel_mps2, reference.accel_mps2, atol=1e-5)
    assert not got.fallback.any()


def test_no_rescue_when_the_primary_backend_solves() -> None:
    scene, proposal, risk = random_scene(np.random.default_rng(3), CFG)
    shield = Shield(SPEEDUP)
    shield.filter(scene, accel_mps2=proposal, risk=risk)
    assert shield.qp_rescues == 0 and shield._rescue is None


def test_rescue_equal_to_primary_is_off() -> None:
    shield = Shield(ShieldConfig(), backend="clarabel", rescue_backend="clarabel")
    assert shield.rescue_backend is None

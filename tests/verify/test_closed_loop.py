"""Shielded platoons behind adversarial human leaders: zero collisions behind a shielded
follower, and with a fixed risk no step ever leaves the safe set (forward invariance)."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import Shield, ShieldConfig
from rarl_safe.verify.adversarial import MODES, AdversarialLeader, rollout


def test_adversary_brakes_at_the_assumed_worst_case() -> None:
    cfg = ShieldConfig()
    for mode in MODES:
        leader = AdversarialLeader(mode, np.random.default_rng(0), cfg.leader_brake)
        accels = [leader.accel(20.0) for _ in range(3000)]
        assert min(accels) == pytest.approx(-cfg.leader_brake)
        assert max(accels) > 0.0
    with pytest.raises(ValueError, match="unknown adversary mode"):
        AdversarialLeader("nice", np.random.default_rng(0), 8.0)


@pytest.mark.parametrize("mode", MODES)
def test_default_suite_rollouts(mode: str) -> None:
    shield = Shield(ShieldConfig())
    stats = rollout(shield, mode, followers=4, steps=500, seed=11, risk="fixed")
    assert stats["vehicle_steps"] == 2000.0
    assert stats["collisions"] == 0.0 and stats["min_gap_m"] > 0.0
    assert stats["barrier_violations"] == 0.0 and stats["min_barrier_m"] >= -1e-9
    # The adversary really pushes: some follower ends up near the boundary of its safe set.
    assert stats["min_barrier_m"] < 1.0


@pytest.mark.slow
def test_long_rollouts_no_collision() -> None:
    """>= 1e5 vehicle-steps over all adversaries, fixed and time-varying (proxy) risk."""
    shield = Shield(ShieldConfig())
    total = 0.0
    for k, mode in enumerate(MODES):
        for risk in ("fixed", "proxy"):
            stats = rollout(shield, mode, followers=8, steps=2200, seed=100 + k, risk=risk)
            total += stats["vehicle_steps"]
            assert stats["collisions"] == 0.0, (mode, risk, stats)
            if risk == "fixed":
                assert stats["barrier_violations"] == 0.0, (mode, stats)
    assert total >= 1e5

"""The check tolerance cannot let an unsafe command through (issue 19).

Reported: with ``check_tol_mps2 = 10`` a ``Shield(cfg, verified=True)`` drove a car at 20 m/s
into a stopped obstacle 60 m ahead, reporting ``unchanged`` every step: a proposal that
missed its barrier row by less than the tolerance was returned as is, and the proofs (which
quantify over commands that satisfy the rows) said nothing about it.
"""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import (
    actuation_interval,
    barrier_m,
    build_rows,
    joint_relations,
    next_barrier_exact,
    step_exact,
)
from rarl_safe.verify.run import verify_config
from rarl_safe.verify.unchecked import unchecked_config


def _drive_at_obstacle(shield: Shield, steps: int = 200) -> tuple[float, list[str]]:
    """One car at 20 m/s, proposing to hold its speed, a stopped obstacle 60 m ahead."""
    cfg = shield.config
    speed, gap, statuses = 20.0, 60.0, []
    for _ in range(steps):
        scene = Scene(speed_mps=[speed], controlled=[True], pairs=[[0, -1]], gap_m=[gap])
        out = shield.filter(scene, accel_mps2=np.array([0.0]), risk=np.array([0.0]))
        statuses.append(out.status)
        next_speed, dist = step_exact(speed, out.accel_mps2[0], cfg.dt_s)
        speed, gap = float(next_speed), gap - float(dist)
        if gap <= 0.0:
            break
    return gap, statuses


def test_loose_tolerance_is_rejected_naming_field_and_range() -> None:
    with pytest.raises(ValueError, match=r"check_tol_mps2 = 10.0 .*\[0, 1e-06\] m/s\^2"):
        ShieldConfig(check_tol_mps2=10.0)


def test_loose_tolerance_built_unchecked_is_refused_by_verify() -> None:
    cfg = unchecked_config(check_tol_mps2=10.0)
    report = verify_config(cfg, only=("rows_well_posed",))
    assert not report.proved
    assert any("check_tol_mps2" in text for text in report.refused)


@pytest.mark.parametrize("tol", [10.0, 1e-6])
def test_no_collision_whatever_the_tolerance(tol: float) -> None:
    """Even built unchecked with the reported tolerance, the shield now stops the car: a
    proposal is returned unchanged only if it meets every row up to rounding."""
    gap, statuses = _drive_at_obstacle(Shield(unchecked_config(check_tol_mps2=tol)))
    assert gap > 0.0, f"collision with check_tol_mps2 = {tol}"
    assert set(statuses) != {"unchanged"}


def test_verified_shield_at_the_largest_tolerance_stops() -> None:
    shield = Shield(ShieldConfig(check_tol_mps2=1e-6), verified=True)
    gap, _ = _drive_at_obstacle(shield)
    assert gap >= ShieldConfig().risk.standstill_gap_m[0] - 1e-9


def test_a_miss_below_the_tolerance_is_still_lowered_to_the_bound() -> None:
    cfg = ShieldConfig(check_tol_mps2=1e-6)
    gap = 48.0  # the barrier row binds: its bound lies inside the actuation interval
    scene = Scene(speed_mps=[20.0], controlled=[True], pairs=[[0, -1]], gap_m=[gap])
    risk = np.array([0.0])
    a_lo, a_hi = actuation_interval(scene.speed_mps, cfg)
    rows = build_rows(scene, risk, a_lo, a_hi, joint_relations(scene), cfg).rows
    bound = float(rows.bound[0])
    assert a_lo[0] < bound < a_hi[0]
    proposal = np.array([bound + 0.5 * cfg.check_tol_mps2])
    out = Shield(cfg).filter(scene, accel_mps2=proposal, risk=risk)
    assert out.status == "closed_form"
    assert float(rows.violation(out.accel_mps2)[0]) <= 0.0
    # ... and the command keeps the barrier, by the exact kinematics.
    h_next = next_barrier_exact(gap, 20.0, 0.0, out.accel_mps2[0], 0.0, 0.0, cfg)
    h_now = float(barrier_m(gap, 20.0, 0.0, 0.0, cfg))
    assert float(h_next) >= (1.0 - cfg.risk.decay_rate[0]) * h_now - 1e-9

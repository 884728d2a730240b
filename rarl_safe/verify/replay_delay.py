"""Replay a ``delay_invariance`` counterexample through the real ``Shield`` and compensator.

The counterexample is a real state at the time of the readings (gap, speeds), the previous
commands of both vehicles (one step of age), the reading errors, the risk and the leader's
next action. The real state now is stepped with ``barrier.step_exact``; the shield sees the
readings, through :class:`rarl_safe.shield.delay.DelayCompensator` (which takes them as
exact and current when ``compensate`` is off); its own command is stepped against the real
state, so a replayed violation is one of the implementation.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import barrier_m, step_exact
from rarl_safe.shield.delay import DelayCompensator, SensedScene


def replay_delay(cex: dict[str, float], cfg: ShieldConfig) -> dict[str, Any]:
    """Run the counterexample of ``delay_invariance`` through ``Shield(cfg)`` for one step.

    Returns the real barrier now (``barrier_m``), the shield's command
    (``shield_accel_mps2``), the real gap and barrier after the step (``next_gap_m``,
    ``next_barrier_m``) and ``violation`` (a description, or None).
    """
    dt = cfg.dt_s
    aged = max(cfg.sensing.delay_steps(dt, True), cfg.sensing.delay_steps(dt, False)) > 0
    g0, v0, u0 = cex["reading_gap_m"], cex["reading_follower_speed_mps"], cex[
        "reading_leader_speed_mps"]
    a0, b0 = cex["previous_follower_accel_mps2"], cex["previous_leader_accel_mps2"]
    risk = cex.get("risk", cex["risk_weight"])
    if aged:
        v1, df0 = step_exact(v0, a0, dt)
        u1, dl0 = step_exact(u0, b0, dt)
        g1 = g0 + float(dl0) - float(df0)
    else:
        v1, u1, g1 = np.asarray(v0), np.asarray(u0), g0
    readings = (g0 + cex["gap_error_m"], v0 + cex["follower_speed_error_mps"],
                u0 + cex["leader_speed_error_mps"])
    shield, comp = Shield(cfg), DelayCompensator(cfg)
    ids = ("ego", "leader")

    def sensed(age: int) -> SensedScene:
        scene = Scene([readings[1], readings[2]], [True, False], [[0, 1]], [readings[0]], ids)
        return SensedScene(scene, np.array([age, age]), np.array([age]), np.array([readings[2]]))

    if aged:  # the step before: the reading is fresh and the ego applied a0
        comp.virtual_scene(sensed(0))
        comp.record(ids, np.array([True, False]), np.array([a0, 0.0]))
    accel, _, _ = comp.filter(shield, sensed(1 if aged else 0),
                              accel_mps2=[cex["follower_accel_mps2"], 0.0], risk=[risk, 0.0])
    v2, df1 = step_exact(v1, accel[0], dt)
    u2, dl1 = step_exact(u1, cex["leader_accel_mps2"], dt)
    g2 = g1 + float(dl1) - float(df1)
    h_now = float(barrier_m(g1, v1, u1, risk, cfg))
    h_next = float(barrier_m(g2, v2, u2, risk, cfg))
    violation = None
    if h_now >= 0.0 and h_next < 0.0:
        violation = (f"real barrier {h_now:.4g} m >= 0 now, the shield commands "
                     f"{float(accel[0]):.4g} m/s^2 on readings off by "
                     f"{cex['gap_error_m']:.4g} m, and the real barrier after the step is "
                     f"{h_next:.4g} m")
    return {"barrier_m": h_now, "shield_accel_mps2": float(accel[0]), "next_gap_m": g2,
            "next_barrier_m": h_next, "violation": violation}

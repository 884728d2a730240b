"""Replay a lemma's counterexample through the real ``Shield`` and its kinematics.

The shield is built on the very configuration (unchecked ones included: ``Shield`` does not
re-validate), fed the counterexample's scene and proposal, and its own output is stepped with
``barrier.step_exact``; the next barrier and gap come from ``barrier.barrier_m``. So a
replayed violation is one of the implementation, not of the verifier's model.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.shield.barrier import barrier_m, step_exact

#: Lemmas whose counterexample is a relation (follower, leader) and what kind of leader.
_KIND = {
    "invariance_vehicle": "human",
    "lane_change_leader": "human",
    "conservative_row_vehicle": "human",
    "no_collision_positive_gap": "human",
    "no_collision_within_step": "human",
    "invariance_obstacle": "obstacle",
    "conflict_zone": "obstacle",
    "lane_change_obstacle": "obstacle",
    "invariance_joint": "controlled",
    "lane_change_follower_controlled": "controlled",
    "conservative_row_joint": "controlled",
}


def _pick(cex: dict[str, float], suffix: str, default: float = 0.0) -> float:
    for key, value in cex.items():
        if key.endswith(suffix):
            return float(value)
    return default


def replay(lemma: str, cex: dict[str, float], cfg: ShieldConfig) -> dict[str, Any]:
    """Run the counterexample of ``lemma`` through ``Shield(cfg)`` for one step.

    Returns the shield's barrier before the step (``barrier_m``), its command
    (``shield_accel_mps2``), the gap and barrier after the step (``next_gap_m``,
    ``next_barrier_m``, with the leader on the counterexample's action) and
    ``violation``: a description of what the replay shows, or None.
    """
    if lemma not in _KIND:
        raise ValueError(f"no replay for lemma {lemma!r}; replayable: {sorted(_KIND)}")
    kind = _KIND[lemma]
    v = _pick(cex, "follower_speed_mps")
    u = 0.0 if kind == "obstacle" else _pick(cex, "leader_speed_mps")
    gap = _pick(cex, "gap_m")
    risk = _pick(cex, "_risk") if any(k.endswith("_risk") for k in cex) else _pick(cex, "risk")
    a = _pick(cex, "follower_accel_mps2")
    a_lead = _pick(cex, "leader_accel_mps2")
    shield = Shield(cfg)
    if kind == "obstacle":
        scene = Scene([v], [True], [[0, -1]], [gap])
        out = shield.filter(scene, accel_mps2=[a], risk=[risk])
        a_f, speeds, accels = float(out.accel_mps2[0]), [v], [out.accel_mps2[0]]
    else:
        scene = Scene([u, v], [kind == "controlled", True], [[1, 0]], [gap])
        out = shield.filter(scene, accel_mps2=[a_lead, a], risk=[0.0, risk])
        a_f = float(out.accel_mps2[1])
        if kind == "controlled":
            a_lead = float(out.accel_mps2[0])
        speeds, accels = [u, v], [a_lead, a_f]
    v_next, dist = step_exact(np.array(speeds), np.array(accels), cfg.dt_s)
    if kind == "obstacle":
        next_gap, u_next = gap - float(dist[0]), 0.0
        v_f_next = float(v_next[0])
    else:
        next_gap, u_next = gap + float(dist[0]) - float(dist[1]), float(v_next[0])
        v_f_next = float(v_next[1])
    before = float(out.barrier_m[0])
    after = float(barrier_m(next_gap, v_f_next, u_next, risk, cfg))
    violation = None
    if before >= 0.0 and gap <= 0.0:
        violation = f"the shield's barrier is {before:.6g} >= 0 at a gap of {gap:.6g} m"
    elif before >= 0.0 and after < 0.0:
        violation = (
            f"barrier {before:.6g} m >= 0 before the step, {after:.6g} m < 0 after it, "
            f"with the shield's own command {a_f:.6g} m/s^2"
        )
    elif before >= 0.0 and next_gap <= 0.0:
        violation = f"the gap after the step is {next_gap:.6g} m"
    return {
        "lemma": lemma,
        "barrier_m": before,
        "shield_accel_mps2": a_f,
        "shield_status": out.status,
        "next_gap_m": next_gap,
        "next_barrier_m": after,
        "violation": violation,
    }

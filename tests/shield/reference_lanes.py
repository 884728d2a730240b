"""The numpy implementation of ``lane_change.admit_lane_changes`` before its compiled kernel
(``rarl_safe/shield/_lane_kernel.py``), kept as the reference the kernel must equal bit for
bit (tests/shield/test_lane_kernel.py)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield import barrier
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.lane_change import LaneChangeDecision, LaneChangeReason, _ego_profile
from rarl_safe.shield.lateral import FOLLOWER, LEADER
from rarl_safe.shield.scene import Scene

FloatArray = NDArray[np.float64]


def admit_lane_changes_numpy(
    scene: Scene,
    proposal: NDArray[np.int64],
    accel_mps2: FloatArray,
    risk: FloatArray,
    cfg: ShieldConfig,
) -> LaneChangeDecision:
    """Decide every controlled vehicle's proposed lane change (see the module docstring)."""
    n = scene.n_vehicles
    lat = scene.lateral
    admitted = np.zeros(n, dtype=np.int64)
    reason = np.zeros(n, dtype=np.int8)
    margin = np.full(n, np.nan)
    blocker = np.full(n, -1, dtype=np.int64)
    pairs: list[tuple[int, int]] = []
    gaps: list[float] = []
    claimed: set[tuple[int, int, int]] = set()
    changing: set[int] = set()
    speed = scene.speed_mps
    for ego in np.flatnonzero(scene.controlled & (proposal != 0)):
        i, side = int(ego), int(proposal[ego])
        r = float(risk[i])
        lead, lead_gap = lat.nearest(i, side, LEADER)
        foll, foll_gap = lat.nearest(i, side, FOLLOWER)

        def refuse(code: LaneChangeReason, value: float, who: int, i: int = i) -> None:
            reason[i], margin[i], blocker[i] = code, value, who

        col = 1 if side > 0 else 0
        if not lat.allowed[i, col]:
            refuse(LaneChangeReason.ROAD, np.nan, -1)
            continue
        if not lat.continues[i, col]:
            refuse(LaneChangeReason.ROUTE, np.nan, -1)
            continue
        involved = [x for x in (lead, foll) if x >= 0 and x in changing]
        # A gap between the same two neighbours (or an empty stretch) is one gap, whichever
        # lane the claimants come from.
        gap_key = (lead, foll, side if lead < 0 and foll < 0 else 0)
        if involved or gap_key in claimed:
            refuse(LaneChangeReason.CONFLICT, np.nan, involved[0] if involved else -1)
            continue
        t, v_ego, x_ego = _ego_profile(float(speed[i]), float(accel_mps2[i]), cfg)
        if lead >= 0:
            u = float(speed[lead])
            h = barrier.barrier_m(lead_gap + u * t - x_ego, v_ego, u, r, cfg)
            if h.min() < 0.0:
                refuse(LaneChangeReason.LEADER, float(h.min()), lead)
                continue
        obstacle_gap = float(lat.obstacle_m[i, col])
        if np.isfinite(obstacle_gap):  # a stationary obstacle: the leader check with u = 0
            h = barrier.barrier_m(obstacle_gap - x_ego, v_ego, 0.0, r, cfg)
            if h.min() < 0.0:
                refuse(LaneChangeReason.OBSTACLE, float(h.min()), -1)
                continue
        if foll >= 0:
            v_f = float(speed[foll])
            comfort = cfg.risk.comfort_brake(r)
            need = barrier.required_gap_m(
                v_f, v_ego, r, cfg, follower_brake_mps2=comfort, leader_brake_mps2=comfort
            )
            slack = foll_gap + x_ego - v_f * t - need
            if scene.controlled[foll]:
                own = barrier.barrier_m(foll_gap, v_f, speed[i], risk[foll], cfg)
                slack = np.minimum(slack, own)
            if slack.min() < 0.0:
                refuse(LaneChangeReason.FOLLOWER, float(slack.min()), foll)
                continue
        admitted[i], reason[i] = side, LaneChangeReason.ADMITTED
        claimed.add(gap_key)
        changing.add(i)
        if lead >= 0:
            pairs.append((i, lead))
            gaps.append(lead_gap)
        if foll >= 0:
            pairs.append((foll, i))
            gaps.append(foll_gap)
        if np.isfinite(obstacle_gap):
            pairs.append((i, -1))
            gaps.append(obstacle_gap)
    return LaneChangeDecision(
        admitted=admitted,
        reason=reason,
        barrier_m=margin,
        neighbour=blocker,
        extra_pairs=np.array(pairs, dtype=np.int64).reshape(-1, 2),
        extra_gaps_m=np.array(gaps, dtype=float),
    )

"""Admission of proposed lane changes against target-lane leaders and followers.

A change is admitted only if, over the whole manoeuvre (``lane_change_duration_s``,
ego on its clipped proposal, neighbours at constant speed), the barrier against the
target-lane leader stays non-negative and the target-lane follower never needs to brake
harder than a comfortable, risk-scheduled deceleration ``b_c(r)`` to keep its
response-time gap behind the ego (the same barrier with both braking at ``b_c``: the
ego may slow down as hard as that without forcing the follower beyond comfort; an
emergency stop of the ego stays covered by the follower's own, human, margin). A
controlled follower must in addition start inside its own safe set behind the ego.
Changes are decided one by one in order of vehicle index; an admitted change claims its
target gap and becomes part of the scene (ego follows the new leader, the new follower
follows the ego) before the next check, so two vehicles are never admitted into the
same gap. A change is also refused onto a lane that does not lead on along the vehicle's
route (``lateral.continues``) or whose stationary obstacle (``lateral.obstacle_m``: its end,
a red light on it) the barrier could not keep over the manoeuvre; an admitted change adds
that obstacle as a relation. Keeping the lane is always
admissible. The same barrier (:func:`barrier.required_gap_m`) serves every check.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield import barrier
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.lateral import FOLLOWER, LEADER
from rarl_safe.shield.scene import Scene

FloatArray = NDArray[np.float64]


class LaneChangeReason(enum.IntEnum):
    """What became of a vehicle's lane-change proposal."""

    NONE = 0
    """No change proposed (or uncontrolled vehicle)."""
    ADMITTED = 1
    """The change is safe against the target lane and was admitted."""
    ROAD = 2
    """The road does not allow a change to that side."""
    LEADER = 3
    """The barrier against the target-lane leader would go negative during the manoeuvre."""
    FOLLOWER = 4
    """The target-lane follower would have to brake harder than comfortable (or, if it is
    controlled, would start outside its safe set)."""
    CONFLICT = 5
    """The target gap was claimed by an earlier admitted change, or a neighbour involved is
    changing lanes itself."""
    ROUTE = 6
    """The target lane does not lead on along the vehicle's route (``lateral.continues``)."""
    OBSTACLE = 7
    """The barrier against the target lane's stationary obstacle (its end, a red light on it)
    would go negative during the manoeuvre."""


@dataclass(frozen=True)
class LaneChangeDecision:
    """Per vehicle: what was admitted, why not, and the relations an admitted change adds."""

    admitted: NDArray[np.int64]
    """(N,) admitted change: -1 right, 0 keep, +1 left."""
    reason: NDArray[np.int8]
    """(N,) a :class:`LaneChangeReason` code."""
    barrier_m: FloatArray
    """(N,) for a refused change, the (most negative) margin of the refusing relation [m]."""
    neighbour: NDArray[np.int64]
    """(N,) for a refused change, the neighbour involved, else -1."""
    extra_pairs: NDArray[np.int64]
    """(E, 2) follower/leader relations the admitted changes add to the scene."""
    extra_gaps_m: FloatArray
    """(E,) their gaps [m]."""

    @property
    def extra_comfort(self) -> NDArray[np.bool_]:
        """(E,) which added relations have the ego as leader: with an uncontrolled follower
        they are comfort relations (the ego's braking is bounded, docs/constraints/comfort.md)."""
        egos = np.flatnonzero(self.admitted != 0)
        return np.isin(self.extra_pairs[:, 1], egos) & (self.extra_pairs[:, 1] >= 0)


def _ego_profile(
    v0: float, a: float, cfg: ShieldConfig
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Times, speeds and distance travelled over the manoeuvre on constant command ``a``."""
    steps = max(1, math.ceil(cfg.lane_change_duration_s / cfg.dt_s))
    t: FloatArray = np.arange(steps + 1, dtype=float) * cfg.dt_s
    v: FloatArray = np.clip(v0 + a * t, 0.0, max(cfg.speed_max_mps, v0))
    dist: FloatArray = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * cfg.dt_s)])
    return t, v, dist


def admit_lane_changes(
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

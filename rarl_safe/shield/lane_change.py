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

from rarl_safe.shield._lane_kernel import lanes_kernel
from rarl_safe.shield.config import ShieldConfig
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
    """Decide every controlled vehicle's proposed lane change (see the module docstring).

    One compiled pass (``shield._lane_kernel``: the numpy version's operations, in its order;
    tests/shield/reference_lanes.py keeps that version)."""
    n = scene.n_vehicles
    egos = np.flatnonzero(scene.controlled & (proposal != 0))
    if egos.size == 0:
        return LaneChangeDecision(
            admitted=np.zeros(n, dtype=np.int64),
            reason=np.zeros(n, dtype=np.int8),
            barrier_m=np.full(n, np.nan),
            neighbour=np.full(n, -1, dtype=np.int64),
            extra_pairs=np.zeros((0, 2), dtype=np.int64),
            extra_gaps_m=np.zeros(0),
        )
    lat = scene.lateral
    # the schedule of every vehicle at its own risk (uncontrolled ones are never read)
    r = np.where(scene.controlled, risk, 0.0)
    sched = cfg.risk
    steps = max(1, math.ceil(cfg.lane_change_duration_s / cfg.dt_s))
    admitted, reason, margin, blocker, pairs, gaps = lanes_kernel(
        egos, proposal, np.asarray(accel_mps2, dtype=float), scene.speed_mps, scene.controlled,
        sched.standstill_gap(r), sched.response_time(r), sched.comfort_brake(r),
        lat.pairs, lat.side, lat.role, lat.gap_m, lat.allowed, lat.continues, lat.obstacle_m,
        steps, cfg.dt_s, cfg.speed_max_mps, 2.0 * cfg.brake_mps2, 2.0 * cfg.leader_brake)
    return LaneChangeDecision(
        admitted=admitted,
        reason=reason,
        barrier_m=margin,
        neighbour=blocker,
        extra_pairs=pairs,
        extra_gaps_m=gaps,
    )

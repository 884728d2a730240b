"""Typed configuration of the shield: actuation, risk schedule, solver choices."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rarl_safe._config import check_field_types, config_from_dict
from rarl_safe.shield.ranges import validate as validate_fields

FloatArray = NDArray[np.float64]

#: Emergency braking assumed for an uncontrolled (human) leader when the config
#: leaves it unset [m/s^2]. Dry-asphalt emergency stops reach about 8 m/s^2.
DEFAULT_LEADER_BRAKE_MPS2 = 8.0


@dataclass(frozen=True)
class RiskSchedule:
    """How the safety margins follow a vehicle's posterior risk ``r`` in [0, 1].

    Each margin is interpolated between its value at ``r = 0`` and at ``r = 1``
    as ``low + (high - low) * r**shape``; margins grow with risk (gap and response
    time increase, the barrier decay rate decreases), so a riskier vehicle keeps
    more distance and approaches the boundary of its safe set more slowly.
    """

    standstill_gap_m: tuple[float, float] = (2.0, 5.0)
    """Gap kept to the leader at standstill [m], at risk 0 and at risk 1."""
    response_time_s: tuple[float, float] = (0.5, 1.5)
    """Response time before braking [s], at risk 0 and 1; must be >= dt_s / 2 (see docs)."""
    decay_rate: tuple[float, float] = (0.25, 0.05)
    """Discrete barrier decay rate gamma per step in (0, 1], at risk 0 and 1 (smaller is safer)."""
    comfort_brake_mps2: tuple[float, float] = (3.5, 2.0)
    """Hardest braking a lane change may impose on a target-lane follower [m/s^2], positive,
    at risk 0 and 1 (non-increasing: a riskier ego leaves the follower more room)."""
    conflict_margin_s: tuple[float, float] = (1.0, 3.0)
    """Time a vehicle must clear a conflict zone ahead of the other's earliest arrival [s],
    at risk 0 and 1 (non-decreasing)."""
    shape: float = 1.0
    """Exponent p of the interpolation ``r**p`` (1 = linear, > 1 = margins rise late)."""

    def __post_init__(self) -> None:
        # Types (every field, declared or not), then the declared table's ranges
        # (rarl_safe/shield/ranges.py, docs/shield.md).
        check_field_types(self)
        validate_fields(self)

    def _interp(self, pair: tuple[float, float], risk: FloatArray) -> FloatArray:
        weight = risk if self.shape == 1.0 else risk**self.shape
        return pair[0] + (pair[1] - pair[0]) * weight

    def standstill_gap(self, risk: ArrayLike) -> FloatArray:
        """Standstill gap d0(r) [m]."""
        return self._interp(self.standstill_gap_m, np.asarray(risk, dtype=float))

    def response_time(self, risk: ArrayLike) -> FloatArray:
        """Response time tau(r) [s]."""
        return self._interp(self.response_time_s, np.asarray(risk, dtype=float))

    def conflict_margin(self, risk: ArrayLike) -> FloatArray:
        """Time margin of a conflict zone [s]."""
        return self._interp(self.conflict_margin_s, np.asarray(risk, dtype=float))

    def comfort_brake(self, risk: ArrayLike) -> FloatArray:
        """Braking a lane change may impose on a target-lane follower [m/s^2]."""
        return self._interp(self.comfort_brake_mps2, np.asarray(risk, dtype=float))

    def decay(self, risk: ArrayLike) -> FloatArray:
        """Barrier decay rate gamma(r) per step."""
        return self._interp(self.decay_rate, np.asarray(risk, dtype=float))


# --- Sensing bounds (issue 22, docs/shield_delay.md): delay and measurement error -------------
#: 3GPP TS 22.186 (V16.2.0) section 5.2, Table 5.2-1, [R.5.2-004] (cooperative driving for
#: vehicle platooning, lowest degree of automation): 30 messages per second, maximum
#: end-to-end latency 25 ms. The newest message is at most one period plus the latency old.
V2V_LATENCY_S, V2V_MESSAGES_PER_S = 0.025, 30.0
#: 3GPP TR 22.837 (integrated sensing and communication), use case 5.28: typical automotive
#: long-range radar KPIs (range accuracy +-10 to +-40 cm, velocity accuracy +-0.03 to
#: +-0.12 m/s) and Table 5.28.6-1 (ADAS long-range radar: max sensing service latency 50 ms,
#: refreshing rate <= 0.2 s). The defaults take the worst end of each range.
RADAR_LATENCY_S, RADAR_REFRESH_S = 0.05, 0.2
RADAR_RANGE_ERROR_M, RADAR_SPEED_ERROR_MPS = 0.4, 0.12
#: The accepted ranges of these bounds (at most 2 s, 5 m, 5 m/s) are declared with every other
#: field's in rarl_safe/shield/ranges.py.


@dataclass(frozen=True)
class SensingBounds:
    """What the shield may assume about the age and accuracy of what it sees.

    A controlled vehicle's own state and a controlled leader's reach the shield over V2V, a
    human vehicle's through the ego's radar; every reading is at most the delay old and off by
    at most the error. The plain :meth:`Shield.filter` on an exact scene is within any bounds;
    :class:`rarl_safe.shield.delay.DelayCompensator` makes the shield sound under them.
    """

    max_delay_s: float = V2V_LATENCY_S + 1.0 / V2V_MESSAGES_PER_S
    """Largest age of a controlled vehicle's state (its own speed, a controlled leader's gap
    and speed) when the shield uses it [s]: V2V latency plus one message period (default
    0.025 + 1/30 s, 3GPP TS 22.186 Table 5.2-1)."""
    human_max_delay_s: float = RADAR_LATENCY_S + RADAR_REFRESH_S
    """Largest age of a human leader's or an obstacle's gap and speed [s]: radar latency plus
    one refresh period (default 0.05 + 0.2 s, 3GPP TR 22.837 Table 5.28.6-1)."""
    gap_error_m: float = RADAR_RANGE_ERROR_M
    """Largest error of a measured gap [m] (default 0.4 m: long-range radar range accuracy,
    3GPP TR 22.837)."""
    speed_error_mps: float = RADAR_SPEED_ERROR_MPS
    """Largest error of a measured speed, own or other [m/s] (default 0.12 m/s: radar
    velocity accuracy, 3GPP TR 22.837)."""
    compensate: bool = True
    """Account for the bounds (docs/shield_delay.md). ``False`` takes every reading as exact
    and current: the unsound shield ``rarl-safe verify`` refutes, kept to show the bounds
    matter."""

    def __post_init__(self) -> None:
        # Types, then the declared table's ranges (rarl_safe/shield/ranges.py, docs/shield.md).
        check_field_types(self)
        validate_fields(self)

    def delay_steps(self, dt_s: float, human: bool) -> int:
        """The largest age in whole control steps (readings are taken at step boundaries)."""
        delay = self.human_max_delay_s if human else self.max_delay_s
        return math.ceil(delay / dt_s - 1e-9)


@dataclass(frozen=True)
class ShieldConfig:
    """Everything the longitudinal shield assumes about the vehicles and the road."""

    dt_s: float = 0.1
    """Control step [s]; accelerations are held constant over one step (ballistic update)."""
    accel_min_mps2: float = -6.0
    """Most negative acceleration a controlled vehicle can command [m/s^2] (its maximum braking)."""
    accel_max_mps2: float = 2.5
    """Largest acceleration a controlled vehicle can command [m/s^2]."""
    speed_max_mps: float = 40.0
    """Speed limit of controlled vehicles [m/s]; the shield never commands a speed above it."""
    leader_brake_mps2: float | None = None
    """Worst-case braking assumed for any leader [m/s^2], positive. ``None`` means
    ``max(8.0, -accel_min_mps2)``. Never gentler than the follower's own maximum braking."""
    allow_speedup: bool = False
    """May the joint QP raise a vehicle's acceleration above its proposal to make room for a
    controlled follower? Off by default: the shield then only ever slows vehicles down."""
    closed_form: bool = True
    """Solve the QP in closed form where its structure allows (vectorised): without speed-up
    by the monotone sweep to its greatest feasible point; with speed-up, vehicles whose rows
    couple no other controlled vehicle. ``False`` sends every controlled vehicle to the QP."""
    sweep_limit: int = 64
    """Most monotone sweeps of the closed-form path before the QP decides (a chain of k
    controlled vehicles, each following the next, settles in k + 1 sweeps)."""
    qp_margin_mps2: float = 1e-6
    """Rows sent to the QP are tightened by this much [m/s^2] (never past the fallback) so that a
    solver tolerance cannot leave the answer on the wrong side of a barrier row."""
    check_tol_mps2: float = 1e-7
    """Tolerance of the final check of every answer against the exact rows [m/s^2]; an answer
    that violates a row by more than this is replaced by the fallback."""
    repair_tol_mps2: float = 1e-4
    """A solver answer that misses rows by at most this [m/s^2] is repaired by lowering the
    followers concerned (then checked again); a larger miss means fallback."""
    conflict_other_accel_mps2: float = 3.0
    """Acceleration assumed for the other vehicle of a conflict when computing its earliest
    arrival at the zone [m/s^2] (a human speeding up towards the zone)."""
    lane_change_duration_s: float = 3.0
    """Duration of a lane change [s]: an admitted change must keep its barriers over it."""
    risk: RiskSchedule = field(default_factory=RiskSchedule)
    """The risk schedule of the margins."""
    sensing: SensingBounds = field(default_factory=SensingBounds)
    """Bounds on the delay and error of what the shield sees (docs/shield_delay.md); used by
    the delay compensator and proved by ``rarl-safe verify``."""

    def __post_init__(self) -> None:
        # Types (every field), then the declared table's ranges, including those between
        # fields (leader_brake_mps2 >= B_F, response time >= dt_s / 2, ...): ranges.py.
        check_field_types(self)
        validate_fields(self)

    @property
    def brake_mps2(self) -> float:
        """The follower's maximum braking B_F = -accel_min_mps2 [m/s^2], positive."""
        return -self.accel_min_mps2

    @property
    def leader_brake(self) -> float:
        """Resolved worst-case leader braking B_L [m/s^2], positive."""
        if self.leader_brake_mps2 is None:
            return max(DEFAULT_LEADER_BRAKE_MPS2, self.brake_mps2)
        return float(self.leader_brake_mps2)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ShieldConfig:
        """Build from plain data (e.g. a TOML table); unknown keys are rejected."""
        return config_from_dict(cls, values)

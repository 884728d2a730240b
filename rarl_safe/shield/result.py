"""What the shield returns: the safe action, what it changed and why."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield.barrier import Rows, RowSet
from rarl_safe.shield.comfort import ComfortBounds
from rarl_safe.shield.lane_change import LaneChangeDecision, LaneChangeReason
from rarl_safe.shield.scene import Scene
from solvers import Solution

_TOL = 1e-9


class Reason(enum.IntEnum):
    """Why a controlled vehicle's command differs (or not) from its proposal."""

    UNCHANGED = 0
    """Proposal returned as is (also: uncontrolled vehicle)."""
    ACTUATION = 1
    """Only clipped to the actuation interval (bounds, speed >= 0, speed limit)."""
    BARRIER = 2
    """Lowered to keep a barrier row (``binding_pair`` names the relation)."""
    SPEEDUP = 3
    """Raised above its proposal so that a controlled follower keeps its barrier."""
    RECOVERING = 4
    """A relation started outside the safe set; the barrier is driven back up."""
    FALLBACK = 5
    """The QP was infeasible, failed or gave an answer that broke a row: maximum braking."""
    COMFORT = 6
    """Raised above its proposal so that a human follower (a comfort relation) never has to
    brake harder than comfortable (``comfort_bound_mps2``)."""
    COMFORT_OVERRIDDEN = 7
    """Brakes harder than its comfort bound because its own barrier rows need it: the ego's
    own safety wins over the follower's comfort."""


@dataclass(frozen=True)
class ShieldResult:
    """Output of :meth:`Shield.filter`; arrays are (N,) unless said otherwise.

    The explanation fields (``reason``, ``binding_pair``, ``barrier_m``, ...) are
    computed on first access, so the control loop pays only for what it reads.
    """

    scene: Scene
    """The scene that was filtered."""
    accel_mps2: NDArray[np.float64]
    """Safe acceleration command [m/s^2]; 0.0 for uncontrolled vehicles. Never NaN, always
    inside the actuation interval."""
    proposal_mps2: NDArray[np.float64]
    """The proposal as given (0.0 for uncontrolled vehicles)."""
    risk: NDArray[np.float64]
    """The risk each vehicle's margins were scheduled with."""
    clipped_mps2: NDArray[np.float64]
    """The proposal clipped to the actuation interval (what the QP stays closest to)."""
    intervened: NDArray[np.bool_]
    """The command differs from the proposal."""
    fallback: NDArray[np.bool_]
    """The vehicle brakes at its maximum because the QP could not be trusted."""
    status: str
    """"unchanged" (the proposal was safe), "closed_form", "qp" or "fallback"."""
    solve_time_s: float
    """Wall time of the whole filter call [s]."""
    qp_solution: Solution | None = None
    """The solver's answer when a QP was solved."""
    rowset: RowSet | None = field(default=None, repr=False)
    """The linear rows the answer satisfies (for inspection and tests)."""
    lanes: LaneChangeDecision | None = field(default=None, repr=False)
    """The lane-change decision, when lane changes were proposed."""
    conflict_stop: NDArray[np.bool_] | None = field(default=None, repr=False)
    """(C, 2) which vehicle of each conflict relation got a stop obstacle at its entry."""
    comfort: ComfortBounds | None = field(default=None, repr=False)
    """The lower bounds of the scene's comfort relations, when it has any."""

    @cached_property
    def comfort_bound_mps2(self) -> NDArray[np.float64]:
        """(N,) smallest command a comfort relation allows the vehicle [m/s^2], nan if none."""
        n = self.scene.n_vehicles
        if self.comfort is None:
            return np.full(n, np.nan)
        out = self.comfort.per_vehicle(n)
        return np.where(np.isfinite(out), out, np.nan)

    @cached_property
    def comfort_overridden(self) -> NDArray[np.bool_]:
        """(N,) the vehicle brakes harder than its comfort bound (its own rows need it)."""
        with np.errstate(invalid="ignore"):
            return self.scene.controlled & (self.accel_mps2 < self.comfort_bound_mps2 - _TOL)

    @property
    def lane_change(self) -> NDArray[np.int64]:
        """(N,) admitted lane change: -1 right, 0 keep, +1 left."""
        if self.lanes is None:
            return np.zeros(self.scene.n_vehicles, dtype=np.int64)
        return self.lanes.admitted

    @property
    def lane_change_reason(self) -> NDArray[np.int8]:
        """(N,) a :class:`LaneChangeReason` code per vehicle."""
        if self.lanes is None:
            return np.zeros(self.scene.n_vehicles, dtype=np.int8)
        return self.lanes.reason

    @property
    def rows(self) -> Rows | None:
        """The barrier rows, or None when the scene had none."""
        return None if self.rowset is None else self.rowset.rows

    @cached_property
    def barrier_m(self) -> NDArray[np.float64]:
        """(M,) barrier h of each relation before the step [m] (nan: uncontrolled follower)."""
        if self.rowset is None:
            return np.full(self.scene.n_pairs, np.nan)
        return self.rowset.barrier_m(self.scene.n_pairs)

    @cached_property
    def required_gap_m(self) -> NDArray[np.float64]:
        """(M,) d_safe of each relation [m] (nan: uncontrolled follower)."""
        return self.scene.gap_m - self.barrier_m

    @cached_property
    def recovering(self) -> NDArray[np.bool_]:
        """The vehicle follows a relation that started outside its safe set."""
        out = np.zeros(self.scene.n_vehicles, dtype=bool)
        unsafe = self.barrier_m < 0.0
        out[self.scene.pairs[unsafe, 0]] = True
        return out

    @cached_property
    def reason(self) -> NDArray[np.int8]:
        """A :class:`Reason` code per vehicle."""
        ctrl = self.scene.controlled
        reason = np.zeros(self.scene.n_vehicles, dtype=np.int8)
        reason[self.intervened] = Reason.ACTUATION
        lowered = ctrl & (self.accel_mps2 < self.clipped_mps2 - _TOL)
        reason[lowered] = Reason.BARRIER
        reason[ctrl & (self.accel_mps2 > self.clipped_mps2 + _TOL)] = Reason.SPEEDUP
        reason[lowered & self.recovering] = Reason.RECOVERING
        if self.comfort is not None:
            bound = self.comfort_bound_mps2
            with np.errstate(invalid="ignore"):
                raised = ctrl & (self.accel_mps2 > self.clipped_mps2 + _TOL) & (
                    self.accel_mps2 <= bound + _TOL
                )
            reason[raised] = Reason.COMFORT
            reason[self.comfort_overridden] = Reason.COMFORT_OVERRIDDEN
        reason[self.fallback] = Reason.FALLBACK
        return reason

    @cached_property
    def binding_pair(self) -> NDArray[np.int64]:
        """Index into ``scene.pairs`` of the relation that limited the vehicle most, or -1."""
        n = self.scene.n_vehicles
        out = np.full(n, -1, dtype=np.int64)
        rows = self.rows
        if rows is not None and rows.size:
            self._binding_rows(rows, out)
        if self.comfort is not None:  # raised for a human follower: that comfort relation
            cb = self.comfort
            order = np.argsort(cb.bound_mps2, kind="stable")  # the tightest bound written last
            raised = self.reason[cb.vehicle[order]] == Reason.COMFORT
            out[cb.vehicle[order][raised]] = cb.pair[order][raised]
        return out

    def _binding_rows(self, rows: Rows, out: NDArray[np.int64]) -> None:
        slack = -rows.violation(self.accel_mps2)
        # A vehicle sped up for its follower is limited by the row in which it leads.
        who = np.where(self.reason[rows.follower] >= Reason.BARRIER, rows.follower, -1)
        lead_rows = rows.leader >= 0
        who_lead = np.where(lead_rows, rows.leader, -1)
        sped = self.reason[np.maximum(who_lead, 0)] == Reason.SPEEDUP
        who = np.where(lead_rows & sped, who_lead, who)
        keep = who >= 0
        order = np.lexsort((slack[keep], who[keep]))
        owner = who[keep][order]
        first = np.ones(order.size, dtype=bool)
        first[1:] = owner[1:] != owner[:-1]
        out[owner[first]] = rows.pair[keep][order][first]

    def explain(self, *, only_changed: bool = True) -> list[str]:
        """One line per controlled vehicle (by default: per changed one) saying what and why."""
        scene = self.scene
        lines = []
        for i in np.flatnonzero(scene.controlled):
            if only_changed and not self.intervened[i]:
                continue
            code = Reason(int(self.reason[i]))
            line = (
                f"vehicle {scene.name(int(i))}: proposed {self.proposal_mps2[i]:+.2f} -> "
                f"{self.accel_mps2[i]:+.2f} m/s^2 [{code.name.lower()}, risk {self.risk[i]:.2f}]"
            )
            k = int(self.binding_pair[i])
            if code in (Reason.COMFORT, Reason.COMFORT_OVERRIDDEN):
                line += self._explain_comfort(int(i))
            elif k >= 0:
                follower, leader = (int(x) for x in scene.pairs[k])
                other = (
                    f"follower {scene.name(follower)}"
                    if follower != i
                    else "obstacle"
                    if leader < 0
                    else f"leader {scene.name(leader)}"
                )
                line += (
                    f" vs {other}: gap {scene.gap_m[k]:.2f} m, required "
                    f"{self.required_gap_m[k]:.2f} m, barrier {self.barrier_m[k]:+.2f} m"
                )
            lines.append(line)
        if self.lanes is not None:
            lines.extend(self._explain_lanes())
        return lines

    def _explain_comfort(self, i: int) -> str:
        assert self.comfort is not None
        cb = self.comfort
        mine = np.flatnonzero(cb.vehicle == i)
        j = int(mine[np.argmax(cb.bound_mps2[mine])])
        follower = int(self.scene.pairs[cb.pair[j], 0])
        line = (
            f" for follower {self.scene.name(follower)}: comfort bound "
            f"{cb.bound_mps2[j]:+.2f} m/s^2, comfort barrier {cb.barrier_m[j]:+.2f} m"
        )
        if self.comfort_overridden[i]:
            k = int(self.binding_pair[i])
            if k >= 0:
                leader = int(self.scene.pairs[k, 1])
                other = "obstacle" if leader < 0 else f"leader {self.scene.name(leader)}"
                line += f"; own safety wins (vs {other}, barrier {self.barrier_m[k]:+.2f} m)"
            else:
                line += "; own safety wins"
        return line

    def _explain_lanes(self) -> list[str]:
        assert self.lanes is not None
        lines = []
        for i in np.flatnonzero(self.lanes.reason >= LaneChangeReason.ROAD):
            code = LaneChangeReason(int(self.lanes.reason[i]))
            line = f"vehicle {self.scene.name(int(i))}: lane change refused [{code.name.lower()}]"
            who = int(self.lanes.neighbour[i])
            if who >= 0:
                line += f" by {self.scene.name(who)}"
            if np.isfinite(self.lanes.barrier_m[i]):
                line += f", margin {self.lanes.barrier_m[i]:+.2f} m"
            lines.append(line)
        return lines

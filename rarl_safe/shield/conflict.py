"""Conflict zones (intersections, roundabouts, merges) as stationary virtual obstacles.

A conflict relation says that two vehicles' paths cross or merge in a zone, how far
each one's front is from the zone's entry and from the point where its rear has left
it, and who has priority (signal phase, right of way, yield rule) or that the shield
may assign a first-come-first-served order between two controlled vehicles.

Every controlled vehicle of a relation gets a stationary obstacle at its entry (a row
``(vehicle, -1)`` with the entry distance as gap, kept by the same braking-aware barrier
as every other relation) unless it may go:

- it is *committed*: it can no longer stop before the entry under the shield's
  discrete-time maximum braking (``entry < v²/(2 B_F) + B_F dt²/8``: the continuous braking
  distance plus the largest excess of the step-wise one, reached by a last partial step at
  speed ``B_F dt / 2``), or is already inside;
- or it has priority and the other vehicle is not committed inside the zone;
- or it can clear the zone (at its current speed) before the other can reach the entry
  (accelerating at ``other_accel_mps2`` from its current speed), with the risk-scheduled
  time margin ``conflict_margin_s(r)`` to spare.

Two vehicles are never both allowed to go within the margin: a vehicle with priority
yields to a committed one that will not clear in time, and between two controlled
vehicles without an assigned priority the one that reaches the entry first goes (ties:
the lower vehicle index, so that first come, first served is a total order).

Liveness (docs/liveness.md): pairwise rules can wait in a circle (a ring of roundabout
entries, each giving way to the next; four vehicles at a four-way conflict). A controlled
vehicle *held* by another controlled one that is itself stopped and not committed waits
for it; where these waits close a cycle, :func:`release_cycles` lets the first vehicle of
the cycle in one total order (smallest entry distance, then index) go and makes the
vehicles it waited for stop for it instead: each of them is controlled, not committed, and
so able to stop at its entry, which keeps the zone free for the one released.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rarl_safe.shield._conflict_kernel import pairwise_stops
from rarl_safe.shield.config import ShieldConfig

FloatArray = NDArray[np.float64]
FIRST_COME = -1  # priority to be assigned by the shield (both vehicles controlled)


@dataclass(frozen=True, init=False)
class ConflictRelations:
    """C conflict relations between pairs of vehicles."""

    pairs: NDArray[np.int64]
    """(C, 2) the two vehicles [a, b] whose paths cross or merge."""
    entry_m: FloatArray
    """(C, 2) distance of each front bumper to the zone entry [m] (<= 0: inside)."""
    exit_m: FloatArray
    """(C, 2) distance each front must travel until its rear has left the zone [m]."""
    priority: NDArray[np.int64]
    """(C,) 0: a has priority, 1: b has priority, -1: first come, first served."""

    def __init__(
        self, pairs: ArrayLike, entry_m: ArrayLike, exit_m: ArrayLike, priority: ArrayLike
    ) -> None:
        pair_arr = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        c = pair_arr.shape[0]
        entry = np.asarray(entry_m, dtype=float).reshape(-1, 2)
        exit_ = np.asarray(exit_m, dtype=float).reshape(-1, 2)
        prio = np.asarray(priority, dtype=np.int64).reshape(-1)
        for name, arr in (("entry_m", entry), ("exit_m", exit_)):
            if arr.shape != (c, 2):
                raise ValueError(f"ConflictRelations.{name} must have shape ({c}, 2)")
            bad = ~np.isfinite(arr)
            if bad.any():
                k = int(np.flatnonzero(bad.any(axis=1))[0])
                raise ValueError(
                    f"ConflictRelations.{name}[{k}] = {arr[k].tolist()} must be finite"
                )
        if prio.shape != (c,) or np.count_nonzero((prio >= -1) & (prio <= 1)) != c:
            raise ValueError("ConflictRelations.priority must be (C,) values in {-1, 0, 1}")
        bad = exit_ < entry
        if bad.any():
            k = int(np.flatnonzero(bad.any(axis=1))[0])
            raise ValueError(f"ConflictRelations.exit_m[{k}] lies before entry_m[{k}]")
        object.__setattr__(self, "pairs", pair_arr)
        object.__setattr__(self, "entry_m", entry)
        object.__setattr__(self, "exit_m", exit_)
        object.__setattr__(self, "priority", prio)

    @classmethod
    def _trusted(
        cls, pairs: NDArray[np.int64], entry_m: FloatArray, exit_m: FloatArray,
        priority: NDArray[np.int64],
    ) -> ConflictRelations:
        """Relations from arrays the constructor would accept as they are (int64 (C, 2)
        pairs, float64 (C, 2) entry and exit, int64 (C,) priority; values checked by
        ``shield._valid.scene_arrays_ok``): the SUMO adapter's fast path; never for user
        input."""
        rel: ConflictRelations = object.__new__(cls)
        fields = rel.__dict__
        fields["pairs"] = pairs
        fields["entry_m"] = entry_m
        fields["exit_m"] = exit_m
        fields["priority"] = priority
        return rel

    @property
    def size(self) -> int:
        """C."""
        return int(self.pairs.shape[0])


def _time_to_cover(dist_m: FloatArray, speed_mps: FloatArray, accel_mps2: float) -> FloatArray:
    """Time to cover ``dist`` from ``speed`` accelerating at ``accel`` (0: constant speed)."""
    dist = np.maximum(dist_m, 0.0)
    if accel_mps2 <= 0.0:
        with np.errstate(divide="ignore"):
            return np.where(dist == 0.0, 0.0, dist / np.maximum(speed_mps, 1e-9))
    return (np.sqrt(speed_mps**2 + 2.0 * accel_mps2 * dist) - speed_mps) / accel_mps2


def yield_obstacles(
    conflicts: ConflictRelations,
    speed_mps: FloatArray,
    controlled: NDArray[np.bool_],
    risk: FloatArray,
    cfg: ShieldConfig,
) -> tuple[NDArray[np.bool_], NDArray[np.int64], FloatArray]:
    """(C, 2) which controlled vehicle of each relation must stop before the zone, and the
    obstacle rows ``(vehicle, -1)`` with their gaps to append to the scene.

    The pairwise rule of the module docstring runs compiled (``shield._conflict_kernel``,
    the numpy version's operations: tests/shield/reference_conflicts.py)."""
    if conflicts.size == 0:
        return np.zeros((0, 2), bool), np.zeros((0, 2), np.int64), np.zeros(0)
    pairs, entry = conflicts.pairs, conflicts.entry_m
    # discrete braking travels up to B dt^2/8 further than v^2/(2B) (found by rarl-safe verify)
    stops, committed = pairwise_stops(
        pairs, entry, conflicts.exit_m, conflicts.priority, speed_mps, controlled,
        cfg.risk.conflict_margin(risk[pairs]), 2.0 * cfg.brake_mps2,
        cfg.brake_mps2 * cfg.dt_s**2 / 8.0, float(cfg.conflict_other_accel_mps2))
    stops = release_cycles(pairs, stops, controlled[pairs], committed, entry)
    side, rel = np.nonzero(stops.T)  # side 0's rows first, each side in relation order
    rows = np.empty((rel.size, 2), dtype=np.int64)
    rows[:, 0] = pairs[rel, side]
    rows[:, 1] = -1
    return stops, rows, np.maximum(entry[rel, side], 0.0)


def release_cycles(pairs: NDArray[np.int64], stops: NDArray[np.bool_],
                   controlled: NDArray[np.bool_], committed: NDArray[np.bool_],
                   entry_m: FloatArray) -> NDArray[np.bool_]:
    """Break circular waits among controlled vehicles (module docstring).

    ``stops`` (C, 2): which side of each relation stops. Vehicle ``u`` *waits for* ``w`` when
    ``u`` stops in a relation with ``w``, ``w`` is controlled, not committed in it, and stops
    in some relation. In every strongly connected set of that graph (a cycle), the vehicle
    first in the order (smallest entry distance over its relations, then index) goes if all
    its stops are waits for members of the set (else the next in that order); those members
    stop for it instead."""
    if stops.size == 0 or not stops.any():
        return stops
    held = np.zeros(int(pairs.max()) + 1, dtype=bool)  # vehicles stopping somewhere
    held[pairs[stops]] = True
    waits = stops & controlled[:, ::-1] & ~committed[:, ::-1] & held[pairs[:, ::-1]]
    if not waits.any():
        return stops
    verts = np.unique(pairs[waits | waits[:, ::-1]])  # sorted: searchsorted maps ids
    n = verts.size
    c_idx, side = np.nonzero(waits)
    reach = np.eye(n, dtype=bool)
    reach[np.searchsorted(verts, pairs[c_idx, side]),
          np.searchsorted(verts, pairs[c_idx, 1 - side])] = True
    for _ in range(max(1, int(np.ceil(np.log2(n))))):  # transitive closure by squaring
        reach |= (reach.astype(np.int64) @ reach.astype(np.int64)) > 0
    same = reach & reach.T  # mutually reachable: the same cycle
    if np.count_nonzero(same) == n:  # waits, but none closes a cycle: nothing to release
        return stops.copy()
    key = np.full(n, np.inf)  # smallest entry distance over the vehicle's relations
    for s_ in (0, 1):
        m = np.isin(pairs[:, s_], verts)
        np.minimum.at(key, np.searchsorted(verts, pairs[m, s_]), entry_m[m, s_])
    out = stops.copy()
    done: set[int] = set()
    for k in range(n):
        members = np.flatnonzero(same[k])
        if members.size < 2 or k in done:
            continue
        done.update(members.tolist())
        other = pairs[:, ::-1]
        in_set = np.isin(other, verts[members])
        for k_r in members[np.lexsort((verts[members], key[members]))].tolist():
            r = int(verts[k_r])
            mine = stops & (pairs == r)
            if not (mine <= (waits & in_set)).all():
                continue  # it also waits for something outside the cycle: the next one
            for c in np.flatnonzero(mine.any(axis=1)).tolist():
                s_r = 0 if pairs[c, 0] == r else 1
                out[c, s_r], out[c, 1 - s_r] = False, True
            break
    return out

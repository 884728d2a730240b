"""The scene the shield sees: vehicles, their speeds and follower/leader relations."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rarl_safe.shield.conflict import ConflictRelations
from rarl_safe.shield.lateral import LateralRelations

#: Leader index of a stationary virtual obstacle (stop line, red light, conflict point,
#: pedestrian): a leader that stands still and never moves towards the follower.
OBSTACLE = -1


def _first_bad(mask: NDArray[np.bool_]) -> int:
    return int(np.flatnonzero(mask)[0])


@dataclass(frozen=True, init=False)
class Scene:
    """N vehicles (controlled or not) and M follower/leader relations.

    ``pairs[k] = (follower, leader)`` says that ``leader`` is ahead of ``follower`` in
    its path with a bumper-to-bumper gap of ``gap_m[k]`` metres; a leader of ``-1`` is
    a stationary virtual obstacle. A follower may have several leaders (a vehicle and
    a stop line, say); the shield keeps every relation safe.
    """

    speed_mps: NDArray[np.float64]
    """(N,) speed of each vehicle [m/s], >= 0."""
    controlled: NDArray[np.bool_]
    """(N,) whether the shield commands the vehicle."""
    pairs: NDArray[np.int64]
    """(M, 2) [follower, leader] vehicle indices; leader -1 = stationary obstacle."""
    gap_m: NDArray[np.float64]
    """(M,) bumper-to-bumper gap of each relation [m], >= 0."""
    vehicle_ids: tuple[str, ...] | None
    """Optional names of the vehicles, used in messages and explanations."""
    lateral: LateralRelations
    """Target-lane leaders and followers, and which lane changes the road allows."""
    conflicts: ConflictRelations
    """Pairs of vehicles whose paths cross or merge in a conflict zone."""
    comfort: NDArray[np.bool_]
    """(M,) relations whose uncontrolled follower the controlled leader must not force to
    brake harder than comfortable (during and right after the leader's lane change, see
    docs/constraints/comfort.md); default all False."""

    def __init__(
        self,
        speed_mps: ArrayLike,
        controlled: ArrayLike,
        pairs: ArrayLike,
        gap_m: ArrayLike,
        vehicle_ids: Sequence[str] | None = None,
        lateral: LateralRelations | None = None,
        conflicts: ConflictRelations | None = None,
        comfort: ArrayLike | None = None,
    ) -> None:
        speed = np.array(speed_mps, dtype=float)
        if speed.ndim != 1:
            raise ValueError(f"Scene.speed_mps must be 1-D (N,), got shape {speed.shape}")
        n = speed.shape[0]
        bad = ~np.isfinite(speed) | (speed < 0.0)
        if bad.any():
            i = _first_bad(bad)
            raise ValueError(
                f"Scene.speed_mps[{i}] = {float(speed[i])}{_name(vehicle_ids, i)} "
                "must be finite and >= 0"
            )
        mask = np.asarray(controlled)
        if mask.shape != (n,):
            raise ValueError(f"Scene.controlled must have shape ({n},), got {mask.shape}")
        if mask.dtype != np.bool_:
            if not np.isin(mask, (0, 1)).all():
                raise ValueError("Scene.controlled must be boolean")
            mask = mask.astype(bool)
        raw_pairs = np.asarray(pairs)
        if raw_pairs.size == 0:
            raw_pairs = raw_pairs.reshape(0, 2)
        if raw_pairs.ndim != 2 or raw_pairs.shape[1] != 2:
            raise ValueError(f"Scene.pairs must have shape (M, 2), got {raw_pairs.shape}")
        if (
            raw_pairs.size
            and not np.issubdtype(raw_pairs.dtype, np.integer)
            and not (np.all(np.isfinite(raw_pairs)) and np.all(raw_pairs == np.round(raw_pairs)))
        ):
            raise ValueError("Scene.pairs must hold integer vehicle indices")
        pair_idx = raw_pairs.astype(np.int64)
        m = pair_idx.shape[0]
        follower, leader = pair_idx[:, 0], pair_idx[:, 1]
        bad = (follower < 0) | (follower >= n)
        if bad.any():
            k = _first_bad(bad)
            raise ValueError(
                f"Scene.pairs[{k}, 0] = {follower[k]} is not a vehicle index in [0, {n})"
            )
        bad = (leader < OBSTACLE) | (leader >= n)
        if bad.any():
            k = _first_bad(bad)
            raise ValueError(
                f"Scene.pairs[{k}, 1] = {leader[k]} is neither a vehicle index in [0, {n}) "
                "nor -1 (stationary obstacle)"
            )
        bad = follower == leader
        if bad.any():
            k = _first_bad(bad)
            raise ValueError(f"Scene.pairs[{k}] = ({follower[k]}, {leader[k]}) follows itself")
        gap = (
            np.array(gap_m, dtype=float).reshape(-1)
            if np.size(gap_m) == 0
            else np.array(gap_m, dtype=float)
        )
        if gap.shape != (m,):
            raise ValueError(f"Scene.gap_m must have shape ({m},) like pairs, got {gap.shape}")
        bad = ~np.isfinite(gap) | (gap < 0.0)
        if bad.any():
            k = _first_bad(bad)
            raise ValueError(
                f"Scene.gap_m[{k}] = {float(gap[k])} (follower {follower[k]}"
                f"{_name(vehicle_ids, int(follower[k]))}) must be finite and >= 0"
            )
        ids: tuple[str, ...] | None = None
        if vehicle_ids is not None:
            ids = tuple(str(v) for v in vehicle_ids)
            if len(ids) != n:
                raise ValueError(f"Scene.vehicle_ids has {len(ids)} names for {n} vehicles")
        object.__setattr__(self, "speed_mps", speed)
        object.__setattr__(self, "controlled", mask)
        object.__setattr__(self, "pairs", pair_idx)
        object.__setattr__(self, "gap_m", gap)
        object.__setattr__(self, "vehicle_ids", ids)
        if lateral is None:
            lateral = LateralRelations.none(n)
        elif lateral.allowed.shape[0] != n:
            raise ValueError(
                f"Scene.lateral describes {lateral.allowed.shape[0]} vehicles, the scene has {n}"
            )
        object.__setattr__(self, "lateral", lateral)
        if conflicts is None:
            conflicts = ConflictRelations(np.zeros((0, 2), np.int64), [], [], [])
        elif conflicts.size and conflicts.pairs.max() >= n:
            raise ValueError(f"Scene.conflicts names vehicle {conflicts.pairs.max()} of {n}")
        object.__setattr__(self, "conflicts", conflicts)
        if comfort is None:
            comfort_arr = np.zeros(m, dtype=bool)
        else:
            comfort_arr = np.asarray(comfort, dtype=bool).reshape(-1)
            if comfort_arr.shape != (m,):
                raise ValueError(
                    f"Scene.comfort must have shape ({m},) like pairs, got {comfort_arr.shape}"
                )
        object.__setattr__(self, "comfort", comfort_arr)

    @property
    def n_vehicles(self) -> int:
        """N."""
        return int(self.speed_mps.shape[0])

    @property
    def n_pairs(self) -> int:
        """M."""
        return int(self.pairs.shape[0])

    def leader_speed_mps(self) -> NDArray[np.float64]:
        """(M,) speed of each relation's leader [m/s] (0 for a stationary obstacle)."""
        leader = self.pairs[:, 1]
        return np.where(leader >= 0, self.speed_mps[np.maximum(leader, 0)], 0.0)

    @classmethod
    def _trusted(
        cls,
        speed_mps: NDArray[np.float64],
        controlled: NDArray[np.bool_],
        pairs: NDArray[np.int64],
        gap_m: NDArray[np.float64],
        vehicle_ids: tuple[str, ...] | None,
        lateral: LateralRelations,
        conflicts: ConflictRelations,
        comfort: NDArray[np.bool_],
    ) -> Scene:
        """A scene from arrays the constructor would accept as they are (float64 (N,) speeds,
        bool (N,) mask, int64 (M, 2) pairs, float64 (M,) gaps, bool (M,) comfort, relations
        of N vehicles), without checking them again: for scenes derived from a validated one
        (:meth:`with_relations` inside ``Shield.filter``) and for the SUMO adapter's, whose
        values one compiled pass has checked (``shield._valid``). Never for user input."""
        scene: Scene = object.__new__(cls)
        fields = scene.__dict__
        fields["speed_mps"] = speed_mps
        fields["controlled"] = controlled
        fields["pairs"] = pairs
        fields["gap_m"] = gap_m
        fields["vehicle_ids"] = vehicle_ids
        fields["lateral"] = lateral
        fields["conflicts"] = conflicts
        fields["comfort"] = comfort
        return scene

    def _with_trusted_relations(
        self, pairs: NDArray[np.int64], gap_m: NDArray[np.float64],
        comfort: NDArray[np.bool_] | None = None,
    ) -> Scene:
        """:meth:`with_relations` for relations the shield derived from this (validated)
        scene itself: int64 (E, 2) pairs of its vehicles (leader -1: obstacle, never the
        follower itself), finite gaps >= 0; the same scene, without the checks."""
        extra_comfort = np.zeros(pairs.shape[0], dtype=bool) if comfort is None else comfort
        return Scene._trusted(
            self.speed_mps,
            self.controlled,
            np.concatenate([self.pairs, pairs.reshape(-1, 2)]),
            np.concatenate([self.gap_m, gap_m.reshape(-1).astype(float, copy=False)]),
            self.vehicle_ids,
            self.lateral,
            self.conflicts,
            np.concatenate([self.comfort, extra_comfort.reshape(-1).astype(bool, copy=False)]),
        )

    def with_relations(
        self, pairs: ArrayLike, gap_m: ArrayLike, comfort: ArrayLike | None = None
    ) -> Scene:
        """This scene with more follower/leader relations appended (validated); ``comfort``
        flags the new ones that are comfort relations (default: none)."""
        extra = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        extra_comfort = (
            np.zeros(extra.shape[0], dtype=bool)
            if comfort is None
            else np.asarray(comfort, dtype=bool).reshape(-1)
        )
        return Scene(
            self.speed_mps,
            self.controlled,
            np.concatenate([self.pairs, extra]),
            np.concatenate([self.gap_m, np.asarray(gap_m, dtype=float).reshape(-1)]),
            self.vehicle_ids,
            self.lateral,
            self.conflicts,
            np.concatenate([self.comfort, extra_comfort]),
        )

    def name(self, index: int) -> str:
        """Human-readable name of vehicle ``index`` ("3" or "3 ('av_3')")."""
        if index < 0:
            return "obstacle"
        return f"{index}{_name(self.vehicle_ids, index)}"


def _name(ids: Sequence[str] | None, index: int) -> str:
    return f" ('{ids[index]}')" if ids is not None and 0 <= index < len(ids) else ""

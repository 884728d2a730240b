"""Target-lane relations of a scene: who leads and follows on each side, and which
lane changes the road allows."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

LEFT, RIGHT = 1, -1
LEADER, FOLLOWER = 1, -1


@dataclass(frozen=True, init=False)
class LateralRelations:
    """K relations between a vehicle and its neighbours in the adjacent lanes.

    ``pairs[k] = (ego, neighbour)``: ``neighbour`` drives in the lane on ``side[k]`` of
    ``ego`` (+1 left, -1 right), ahead of it (``role[k] = +1``, the target-lane leader) or
    behind it (``role[k] = -1``, the target-lane follower), ``gap_m[k]`` metres apart
    bumper to bumper along the road. ``allowed[i]`` = (right, left): which changes the road
    allows vehicle ``i`` (a lane exists, no solid line, not in a junction).

    Optional, per vehicle and side (right, left) like ``allowed``: ``obstacle_m``, the gap from
    the vehicle's front to the first stationary obstacle of the target lane (its end, the stop
    line of a red or yellow light on it; inf: none), and ``continues``, whether the target lane
    leads on along the vehicle's route (default: every lane does).
    """

    pairs: NDArray[np.int64]
    """(K, 2) [ego, neighbour] vehicle indices."""
    side: NDArray[np.int64]
    """(K,) +1 the neighbour is in the left lane, -1 in the right lane."""
    role: NDArray[np.int64]
    """(K,) +1 the neighbour is ahead (target-lane leader), -1 behind (follower)."""
    gap_m: NDArray[np.float64]
    """(K,) bumper-to-bumper longitudinal gap [m], >= 0."""
    allowed: NDArray[np.bool_]
    """(N, 2) lane change allowed to the right (column 0) and to the left (column 1)."""
    obstacle_m: NDArray[np.float64]
    """(N, 2) gap to the target lane's first stationary obstacle [m] (right, left); inf: none."""
    continues: NDArray[np.bool_]
    """(N, 2) the target lane (right, left) leads on along the vehicle's route."""

    def __init__(
        self,
        pairs: ArrayLike,
        side: ArrayLike,
        role: ArrayLike,
        gap_m: ArrayLike,
        allowed: ArrayLike,
        obstacle_m: ArrayLike | None = None,
        continues: ArrayLike | None = None,
    ) -> None:
        allowed_arr = np.asarray(allowed, dtype=bool)
        if allowed_arr.ndim != 2 or allowed_arr.shape[1] != 2:
            raise ValueError(
                f"LateralRelations.allowed must have shape (N, 2), got {allowed_arr.shape}"
            )
        n = allowed_arr.shape[0]
        pair_arr = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        k = pair_arr.shape[0]
        arrays = {}
        for name, values in (("side", side), ("role", role)):
            arr = np.asarray(values, dtype=np.int64).reshape(-1)
            if arr.shape != (k,):
                raise ValueError(f"LateralRelations.{name} must have shape ({k},), got {arr.shape}")
            bad = (arr != 1) & (arr != -1)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(f"LateralRelations.{name}[{i}] = {int(arr[i])} must be +1 or -1")
            arrays[name] = arr
        gap = np.asarray(gap_m, dtype=float).reshape(-1)
        if gap.shape != (k,):
            raise ValueError(f"LateralRelations.gap_m must have shape ({k},), got {gap.shape}")
        bad = ~np.isfinite(gap) | (gap < 0.0)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(f"LateralRelations.gap_m[{i}] = {float(gap[i])} must be finite, >= 0")
        for col in (0, 1):
            bad = (pair_arr[:, col] < 0) | (pair_arr[:, col] >= n)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(
                    f"LateralRelations.pairs[{i}, {col}] = {int(pair_arr[i, col])} "
                    f"is not a vehicle index in [0, {n})"
                )
        bad = pair_arr[:, 0] == pair_arr[:, 1]
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"LateralRelations.pairs[{i}] relates vehicle {pair_arr[i, 0]} to itself"
            )
        object.__setattr__(self, "pairs", pair_arr)
        object.__setattr__(self, "side", arrays["side"])
        object.__setattr__(self, "role", arrays["role"])
        object.__setattr__(self, "gap_m", gap)
        object.__setattr__(self, "allowed", allowed_arr)
        if obstacle_m is None:
            obstacle = np.full((n, 2), np.inf)
        else:
            obstacle = np.asarray(obstacle_m, dtype=float)
            if obstacle.shape != (n, 2):
                raise ValueError(
                    f"LateralRelations.obstacle_m must have shape ({n}, 2), got {obstacle.shape}"
                )
            bad = np.isnan(obstacle) | (obstacle < 0.0)
            if bad.any():
                i, col = (int(x) for x in np.argwhere(bad)[0])
                raise ValueError(
                    f"LateralRelations.obstacle_m[{i}, {col}] = {float(obstacle[i, col])} "
                    "must be >= 0 (inf: no obstacle)"
                )
        if continues is None:
            cont = np.ones((n, 2), dtype=bool)
        else:
            cont = np.asarray(continues, dtype=bool)
            if cont.shape != (n, 2):
                raise ValueError(
                    f"LateralRelations.continues must have shape ({n}, 2), got {cont.shape}"
                )
        object.__setattr__(self, "obstacle_m", obstacle)
        object.__setattr__(self, "continues", cont)

    @classmethod
    def _trusted(
        cls,
        pairs: NDArray[np.int64],
        side: NDArray[np.int64],
        role: NDArray[np.int64],
        gap_m: NDArray[np.float64],
        allowed: NDArray[np.bool_],
        obstacle_m: NDArray[np.float64],
        continues: NDArray[np.bool_],
    ) -> LateralRelations:
        """Relations from arrays the constructor would accept as they are (its dtypes and
        shapes, values checked by ``shield._valid.scene_arrays_ok``): the SUMO adapter's fast
        path; never for user input."""
        rel: LateralRelations = object.__new__(cls)
        fields = rel.__dict__
        fields["pairs"] = pairs
        fields["side"] = side
        fields["role"] = role
        fields["gap_m"] = gap_m
        fields["allowed"] = allowed
        fields["obstacle_m"] = obstacle_m
        fields["continues"] = continues
        return rel

    @classmethod
    def none(cls, n_vehicles: int) -> LateralRelations:
        """No neighbours and no lane change allowed (the default of a scene)."""
        return cls(np.zeros((0, 2), dtype=np.int64), [], [], [], np.zeros((n_vehicles, 2), bool))

    def nearest(self, ego: int, side: int, role: int) -> tuple[int, float]:
        """(neighbour index, gap) of the nearest neighbour in that place, or (-1, inf)."""
        hit = (self.pairs[:, 0] == ego) & (self.side == side) & (self.role == role)
        if not hit.any():
            return -1, float("inf")
        k = np.flatnonzero(hit)[np.argmin(self.gap_m[hit])]
        return int(self.pairs[k, 1]), float(self.gap_m[k])

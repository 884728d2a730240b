"""What the risk features read from a scene: arrays, described by a Protocol.

The SUMO bridge's ``scenarios.sumo.scene.Scene`` satisfies :class:`RiskScene` as it is, and so
does any small dataclass a test builds; nothing here imports SUMO. The members are read-only
properties so that a dataclass with plain (mutable) fields of the same names satisfies it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from rarl_safe.risk.kernels.features import scene_values_ok

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


@runtime_checkable
class RiskScene(Protocol):
    """N vehicles and M follower/leader relations (the shield's convention)."""

    @property
    def ids(self) -> Sequence[str]:
        """(N,) unique vehicle ids; per-vehicle filter state follows them between steps."""
        ...

    @property
    def speed_mps(self) -> NDArray[Any]:
        """(N,) speed [m/s], >= 0."""
        ...

    @property
    def accel_mps2(self) -> NDArray[Any]:
        """(N,) acceleration over the last step [m/s^2] (evidence of human aggressiveness)."""
        ...

    @property
    def lane_index(self) -> NDArray[Any]:
        """(N,) lane index on the vehicle's road, >= 0 (0 = rightmost)."""
        ...

    @property
    def xy_m(self) -> NDArray[Any]:
        """(N, 2) position of the front bumper [m]."""
        ...

    @property
    def controlled(self) -> NDArray[Any]:
        """(N,) whether the vehicle is an AV; the others are humans."""
        ...

    @property
    def pairs(self) -> NDArray[Any]:
        """(M, 2) [follower, leader] indices; leader -1 = stationary obstacle."""
        ...

    @property
    def gap_m(self) -> NDArray[Any]:
        """(M,) bumper-to-bumper gap of each relation [m], >= 0."""
        ...


@dataclass(frozen=True)
class ArrayScene:
    """A plain :class:`RiskScene`: the arrays themselves (for simulators without a scene
    object of their own; fields as documented on :class:`RiskScene`)."""

    ids: Sequence[str]
    speed_mps: NDArray[Any]
    accel_mps2: NDArray[Any]
    lane_index: NDArray[Any]
    xy_m: NDArray[Any]
    controlled: NDArray[Any]
    pairs: NDArray[Any]
    gap_m: NDArray[Any]


@dataclass(frozen=True)
class CheckedScene:
    """The arrays of a :class:`RiskScene` after validation, with fixed dtypes."""

    ids: tuple[str, ...]
    speed_mps: FloatArray
    accel_mps2: FloatArray
    lane_index: IntArray
    xy_m: FloatArray
    controlled: BoolArray
    pairs: IntArray
    gap_m: FloatArray

    @property
    def n(self) -> int:
        """N, the number of vehicles."""
        return len(self.ids)

    @cached_property
    def speed_ext(self) -> FloatArray:
        """(N + 1,) speeds with a trailing 0: indexing it with a leader -1 gives an obstacle's
        speed."""
        ext = np.zeros(len(self.ids) + 1)
        ext[:-1] = self.speed_mps
        return ext


def _finite(name: str, values: FloatArray, ids: Sequence[str] | None = None,
            non_negative: bool = False) -> None:
    bad = ~np.isfinite(values)
    if non_negative:
        bad |= values < 0.0
    if bad.any():
        where = np.argwhere(bad)[0]
        index = ", ".join(str(int(i)) for i in where)
        who = f" (vehicle '{ids[int(where[0])]}')" if ids is not None else ""
        need = "finite and >= 0" if non_negative else "finite"
        raise ValueError(f"scene.{name}[{index}] = {float(values[tuple(where)])}{who} "
                         f"must be {need}")


def _shaped(name: str, values: NDArray[Any], shape: tuple[int, ...]) -> None:
    if values.shape != shape:
        raise ValueError(f"scene.{name} must have shape {shape}, got {values.shape}")


_LAST_IDS: tuple[tuple[str, ...], tuple[str, ...]] = ((), ())
"""The last ids that :func:`_checked_ids` accepted, as given and as checked: a rollout passes
the same ids step after step, so comparing with them replaces the conversion and the
uniqueness check (only a tuple of exact ``str`` is remembered: an equal tuple of other types,
``1.0 == 1``, may convert to other strings)."""


def _checked_ids(raw: Sequence[str]) -> tuple[str, ...]:
    """``scene.ids`` as a tuple of str; ``ValueError`` naming the first repeated id."""
    global _LAST_IDS
    given = tuple(raw)
    last_given, last_ids = _LAST_IDS
    if given == last_given:
        return last_ids
    ids = tuple(map(str, given))
    if len(set(ids)) != len(ids):
        seen: dict[str, int] = {}
        for i, vid in enumerate(ids):
            if vid in seen:
                raise ValueError(f"scene.ids[{i}] = '{vid}' repeats scene.ids[{seen[vid]}]")
            seen[vid] = i
    if all(type(v) is str for v in given):
        _LAST_IDS = (given, ids)
    return ids


_new = object.__new__
# dtype instances, not types: numpy converts a type on every call (~0.1 us each)
_F8, _I8, _BOOL = np.dtype(np.float64), np.dtype(np.int64), np.dtype(np.bool_)


def check_scene(scene: RiskScene) -> CheckedScene:
    """Validate a scene; ``ValueError`` names the field and the first bad index.

    The values of a valid scene are checked by one compiled loop
    (``kernels.features.scene_values_ok``); only when it finds a problem (or a shape or
    dtype is wrong) do the field-by-field checks run, in their fixed order, to name it.
    """
    ids = _checked_ids(scene.ids)
    n = len(ids)
    # C order: the kernels are compiled for contiguous arrays (a strided view, as SUMO's
    # speeds are, is copied, which costs less than a second compiled version)
    speed = np.asarray(scene.speed_mps, dtype=_F8, order="C")
    accel = np.asarray(scene.accel_mps2, dtype=_F8, order="C")
    lane = np.asarray(scene.lane_index)
    xy = np.asarray(scene.xy_m, dtype=_F8, order="C")
    controlled = np.asarray(scene.controlled)
    pairs = np.asarray(scene.pairs)
    gap = np.asarray(scene.gap_m, dtype=_F8, order="C")
    if pairs.size == 0:
        pairs = pairs.reshape(0, 2)
        gap = gap.reshape(-1)
    # dtype.kind "iu": signed or unsigned integers (np.issubdtype costs microseconds a call)
    if (speed.shape == accel.shape == lane.shape == controlled.shape == (n,)
            and xy.shape == (n, 2) and (lane.dtype.kind in "iu" or not lane.size)
            and pairs.ndim == 2 and pairs.shape[1] == 2
            and (pairs.dtype.kind in "iu" or not pairs.size) and gap.shape == pairs.shape[:1]):
        lane = lane.astype(_I8, order="C", copy=False)
        pairs = pairs.astype(_I8, order="C", copy=False)
        if scene_values_ok(speed, accel, xy, lane, pairs, gap):
            if controlled.dtype is not _BOOL:
                controlled = controlled.astype(_BOOL)
            # the dataclass's frozen __init__ costs 3 us: fill the instance's fields directly
            checked: CheckedScene = _new(CheckedScene)
            fields = checked.__dict__
            fields["ids"] = ids
            fields["speed_mps"] = speed
            fields["accel_mps2"] = accel
            fields["lane_index"] = lane
            fields["xy_m"] = xy
            fields["controlled"] = controlled
            fields["pairs"] = pairs
            fields["gap_m"] = gap
            return checked
    return _check_fields(scene, ids)


def _check_fields(scene: RiskScene, ids: tuple[str, ...]) -> CheckedScene:
    """The field-by-field checks: raise ``ValueError`` for the first problem, in a fixed
    order (shapes and values of the vehicle fields, lanes, pairs, gaps)."""
    n = len(ids)
    speed = np.asarray(scene.speed_mps, dtype=float)
    accel = np.asarray(scene.accel_mps2, dtype=float)
    lane = np.asarray(scene.lane_index)
    xy = np.asarray(scene.xy_m, dtype=float)
    controlled = np.asarray(scene.controlled)
    for name, arr, shape in (("speed_mps", speed, (n,)), ("accel_mps2", accel, (n,)),
                             ("lane_index", lane, (n,)), ("xy_m", xy, (n, 2)),
                             ("controlled", controlled, (n,))):
        _shaped(name, arr, shape)
    _finite("speed_mps", speed, ids, non_negative=True)
    _finite("accel_mps2", accel, ids)
    _finite("xy_m", xy, ids)
    # (also unsigned lanes too large for int64)
    if lane.size and (lane.dtype.kind not in "iu"
                      or int(np.minimum.reduce(lane.astype(np.int64))) < 0):
        raise ValueError("scene.lane_index must hold integers >= 0")
    pairs = np.asarray(scene.pairs)
    if pairs.size == 0:
        pairs = pairs.reshape(0, 2)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or (
            pairs.size and pairs.dtype.kind not in "iu"):
        raise ValueError(f"scene.pairs must be an integer array of shape (M, 2), "
                         f"got {pairs.dtype} {pairs.shape}")
    pairs = pairs.astype(np.int64, copy=False)
    m = pairs.shape[0]
    bad = (pairs[:, 0] < 0) | (pairs[:, 0] >= n) | (pairs[:, 1] < -1) | (pairs[:, 1] >= n)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"scene.pairs[{k}] = {pairs[k].tolist()} is out of range for "
                         f"{n} vehicles (leader -1 = obstacle)")
    gap = np.asarray(scene.gap_m, dtype=float).reshape(-1) if m == 0 else np.asarray(
        scene.gap_m, dtype=float)
    _shaped("gap_m", gap, (m,))
    _finite("gap_m", gap, non_negative=True)
    return CheckedScene(ids=ids, speed_mps=speed, accel_mps2=accel,
                        lane_index=lane.astype(np.int64, copy=False), xy_m=xy,
                        controlled=controlled.astype(bool, copy=False), pairs=pairs, gap_m=gap)

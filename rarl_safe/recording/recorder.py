"""Build a :class:`~rarl_safe.recording.recording.Recording` one step at a time.

A :class:`Recorder` knows nothing of SUMO or of the shield: the caller hands it each step's
vehicle arrays (:meth:`Recorder.frame`) and every collision (:meth:`Recorder.collision`);
:mod:`rarl_safe.shielded_sumo.recording` feeds it from a SUMO world, the replay from a
recorded scene.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from rarl_safe.recording.recording import (
    COLLIDED,
    CONTROLLED,
    FALLBACK,
    INTERVENED,
    LANE_CHANGE_REFUSED,
    Recording,
)

_SCENARIOS_ROOT = Path(__file__).resolve().parents[2] / "scenarios"


def net_reference(net_file: Path | str | None) -> dict[str, Any]:
    """``net_file`` and ``net_sha256`` for a recording's meta: the path relative to the
    ``scenarios`` package when the network is one of its own (so a recording made in one
    checkout renders in another), else as given."""
    if net_file is None:
        return {"net_file": None, "net_sha256": None}
    path = Path(net_file).resolve()
    try:
        ref = str(path.relative_to(_SCENARIOS_ROOT))
    except ValueError:
        ref = str(net_file)
    return {"net_file": ref, "net_sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def resolve_net(meta: dict[str, Any]) -> Path | None:
    """The network file a recording refers to (None: it has none); an error when it is not
    found."""
    ref = meta.get("net_file")
    if not ref:
        return None
    for candidate in (_SCENARIOS_ROOT / ref, Path(ref)):
        if candidate.is_file():
            return candidate
    raise ValueError(f"the recording's network file {ref!r} was not found (looked under "
                     f"the scenarios package and relative to the current folder)")


def _bool(values: ArrayLike | None, n: int, name: str) -> np.ndarray:
    if values is None:
        return np.zeros(n, dtype=bool)
    out = np.asarray(values, dtype=bool).reshape(-1)
    if out.shape[0] != n:
        raise ValueError(f"{name} has {out.shape[0]} entries for {n} vehicles")
    return out


class Recorder:
    """Collects frames and collisions; :meth:`recording` gives the arrays.

    ``meta``: what the run was (source, scenario, seed, ...); ``dt_s``: step length;
    ``net_file``: the SUMO network the positions refer to (None: none); ``lanes``: lane
    outlines to draw instead, one (P, 2) polyline each.
    """

    def __init__(self, meta: dict[str, Any], dt_s: float, net_file: Path | str | None = None,
                 lanes: Sequence[ArrayLike] = ()) -> None:
        self.meta = {**meta, "dt_s": float(dt_s), **net_reference(net_file)}
        self._index: dict[str, int] = {}
        self._time: list[float] = []
        self._start = [0]
        self._cols: dict[str, list[np.ndarray]] = {k: [] for k in (
            "vehicle", "centre_m", "heading_rad", "length_m", "width_m", "speed_mps", "risk",
            "flags", "lane_change")}
        self._collisions: list[tuple[int, int, int, int, float, float]] = []
        self._lanes = [np.asarray(p, dtype=np.float32).reshape(-1, 2) for p in lanes]

    def _vid(self, vid: str) -> int:
        return self._index.setdefault(vid, len(self._index))

    def frame(self, time_s: float, ids: Sequence[str], centre_m: ArrayLike,
              heading_rad: ArrayLike, length_m: ArrayLike, width_m: ArrayLike,
              speed_mps: ArrayLike, *, risk: ArrayLike | None = None,
              controlled: ArrayLike | None = None, intervened: ArrayLike | None = None,
              fallback: ArrayLike | None = None, lane_change: ArrayLike | None = None,
              lane_change_refused: ArrayLike | None = None) -> None:
        """One step: (N,) arrays aligned with ``ids`` (``centre_m`` (N, 2)); absent flags are
        False, absent risk NaN."""
        n = len(ids)
        centre = np.asarray(centre_m, dtype=np.float32).reshape(n, 2)
        flags = np.zeros(n, dtype=np.uint8)
        for bit, values, name in ((CONTROLLED, controlled, "controlled"),
                                  (INTERVENED, intervened, "intervened"),
                                  (FALLBACK, fallback, "fallback"),
                                  (LANE_CHANGE_REFUSED, lane_change_refused,
                                   "lane_change_refused")):
            flags[_bool(values, n, name)] |= bit
        c = self._cols
        c["vehicle"].append(np.array([self._vid(v) for v in ids], dtype=np.int32).reshape(n))
        c["centre_m"].append(centre)
        for key, values in (("heading_rad", heading_rad), ("length_m", length_m),
                            ("width_m", width_m), ("speed_mps", speed_mps)):
            arr = np.asarray(values, dtype=np.float32).reshape(-1)
            if arr.shape[0] != n:
                raise ValueError(f"{key} has {arr.shape[0]} entries for {n} vehicles")
            c[key].append(arr)
        c["risk"].append(np.full(n, np.nan, dtype=np.float32) if risk is None
                         else np.asarray(risk, dtype=np.float32).reshape(n))
        c["flags"].append(flags)
        c["lane_change"].append(np.zeros(n, dtype=np.int8) if lane_change is None
                                else np.asarray(lane_change, dtype=np.int8).reshape(n))
        self._time.append(float(time_s))
        self._start.append(self._start[-1] + n)

    def mark(self, ids: Sequence[str], *, intervened: ArrayLike | None = None,
             fallback: ArrayLike | None = None,
             lane_change_refused: ArrayLike | None = None) -> None:
        """Set flags of vehicles ``ids`` in the last frame, for a loop that learns what the
        shield did only after the step (e.g. from a wrapper's ``infos``); an id not in that
        frame is an error."""
        if not self._time:
            raise ValueError("mark before the first frame")
        frame = len(self._time) - 1
        where = {int(v): k for k, v in enumerate(self._cols["vehicle"][frame].tolist())}
        rows = []
        for vid in ids:
            k = where.get(self._index.get(vid, -1))
            if k is None:
                raise ValueError(f"vehicle {vid!r} is not in the last frame")
            rows.append(k)
        flags = self._cols["flags"][frame]
        for bit, values, name in ((INTERVENED, intervened, "intervened"),
                                  (FALLBACK, fallback, "fallback"),
                                  (LANE_CHANGE_REFUSED, lane_change_refused,
                                   "lane_change_refused")):
            if values is not None:
                on = _bool(values, len(rows), name)
                flags[np.asarray(rows, dtype=np.int64)[on]] |= bit

    def collision(self, collider: str, victim: str, at_fault: str | None) -> None:
        """A collision during the last frame's step: both vehicles get the COLLIDED flag in
        that frame; the event is placed at the victim's (else the collider's) centre."""
        if not self._time:
            raise ValueError("collision before the first frame")
        frame = len(self._time) - 1
        lo = self._start[frame]
        rows = {int(v): lo + k for k, v in enumerate(self._cols["vehicle"][frame].tolist())}
        idx = [self._index.get(v, -1) for v in (collider, victim)]
        xy = (float("nan"), float("nan"))
        for vid in (idx[1], idx[0]):
            if vid in rows:
                self._cols["flags"][frame][rows[vid] - lo] |= COLLIDED
        for vid in (idx[1], idx[0]):
            if vid in rows:
                x, y = self._cols["centre_m"][frame][rows[vid] - lo]
                xy = (float(x), float(y))
                break
        fault = self._index.get(at_fault, -1) if at_fault is not None else -1
        self._collisions.append((frame, idx[0], idx[1], fault, *xy))

    def recording(self) -> Recording:
        """The arrays collected so far."""
        c = self._cols

        def cat(key: str, dtype: type, width: int = 0) -> np.ndarray:
            parts = c[key]
            if parts:
                return np.concatenate(parts).astype(dtype, copy=False)
            return np.zeros((0, width) if width else 0, dtype=dtype)

        ids = sorted(self._index, key=self._index.__getitem__)
        ev = np.array(self._collisions, dtype=float).reshape(-1, 6)
        lane_start = np.cumsum([0] + [len(p) for p in self._lanes]).astype(np.int64)
        return Recording(
            meta=dict(self.meta), time_s=np.asarray(self._time, dtype=np.float64),
            frame_start=np.asarray(self._start, dtype=np.int64),
            vehicle_ids=np.array(ids, dtype=np.str_), vehicle=cat("vehicle", np.int32),
            centre_m=cat("centre_m", np.float32, 2), heading_rad=cat("heading_rad", np.float32),
            length_m=cat("length_m", np.float32), width_m=cat("width_m", np.float32),
            speed_mps=cat("speed_mps", np.float32), risk=cat("risk", np.float32),
            flags=cat("flags", np.uint8), lane_change=cat("lane_change", np.int8),
            collision_frame=ev[:, 0].astype(np.int32),
            collision_vehicles=ev[:, 1:3].astype(np.int32),
            collision_at_fault=ev[:, 3].astype(np.int32),
            collision_xy_m=ev[:, 4:6].astype(np.float32),
            lane_xy_m=(np.concatenate(self._lanes) if self._lanes
                       else np.zeros((0, 2), dtype=np.float32)),
            lane_start=lane_start,
        )

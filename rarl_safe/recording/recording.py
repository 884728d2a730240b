"""A recorded run: per-step vehicle states, what the shield did, collisions, and the road.

The file is a compressed ``.npz`` (numpy's zip of ``.npy`` arrays) whose zip entries carry a
fixed timestamp, so two recordings of the same seeded run are identical byte for byte. Rows
are vehicle-steps, grouped by frame: the rows of frame ``k`` are
``frame_start[k]:frame_start[k + 1]``.

Arrays (R vehicle-steps, T frames, U vehicles, E collisions, L lane polylines of P points):

* ``time_s`` (T,), ``frame_start`` (T + 1,);
* ``vehicle_ids`` (U,) str, ``vehicle`` (R,) index into ``vehicle_ids``;
* ``centre_m`` (R, 2) rectangle centre, ``heading_rad`` (R,) (0 = +x, counter-clockwise),
  ``length_m``, ``width_m``, ``speed_mps`` (R,);
* ``risk`` (R,) the posterior risk the shield took (NaN: not computed);
* ``flags`` (R,) uint8 bit field (:data:`CONTROLLED`, :data:`INTERVENED`, :data:`FALLBACK`,
  :data:`LANE_CHANGE_REFUSED`, :data:`COLLIDED`), ``lane_change`` (R,) int8 the proposed
  lane change (-1 right, 0 none, +1 left);
* ``collision_frame`` (E,), ``collision_vehicles`` (E, 2) [collider, victim] and
  ``collision_at_fault`` (E,) indices into ``vehicle_ids`` (-1: not a recorded vehicle / no
  controlled vehicle at fault), ``collision_xy_m`` (E, 2);
* ``lane_xy_m`` (P, 2) and ``lane_start`` (L + 1,): lane outlines of recordings without a
  network file (replayed data with a lane map); empty otherwise;
* ``meta``: a JSON object: ``source`` ("sumo" or "replay"), ``dt_s``, ``net_file`` (the SUMO
  network it refers to: a path relative to the ``scenarios`` package when it lies there,
  else as given; null without one), ``net_sha256``, and what the run was (scenario, seed,
  controller, shielded, ...).
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe._io import write_atomic

CONTROLLED, INTERVENED, FALLBACK, LANE_CHANGE_REFUSED, COLLIDED = 1, 2, 4, 8, 16
FORMAT_VERSION = 1
#: zip entries' timestamp: fixed, so that equal content gives equal bytes
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


@dataclass(frozen=True)
class Recording:
    """The arrays of a recording (module docstring) and its ``meta`` dictionary."""

    meta: dict[str, Any]
    time_s: NDArray[np.float64]
    frame_start: NDArray[np.int64]
    vehicle_ids: NDArray[np.str_]
    vehicle: NDArray[np.int32]
    centre_m: NDArray[np.float32]
    heading_rad: NDArray[np.float32]
    length_m: NDArray[np.float32]
    width_m: NDArray[np.float32]
    speed_mps: NDArray[np.float32]
    risk: NDArray[np.float32]
    flags: NDArray[np.uint8]
    lane_change: NDArray[np.int8]
    collision_frame: NDArray[np.int32]
    collision_vehicles: NDArray[np.int32]
    collision_at_fault: NDArray[np.int32]
    collision_xy_m: NDArray[np.float32]
    lane_xy_m: NDArray[np.float32]
    lane_start: NDArray[np.int64]

    @property
    def frames(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def dt_s(self) -> float:
        return float(self.meta["dt_s"])

    def rows(self, frame: int) -> slice:
        """The rows of frame ``frame``."""
        return slice(int(self.frame_start[frame]), int(self.frame_start[frame + 1]))

    def lanes(self) -> list[NDArray[np.float32]]:
        """The stored lane outlines, one (P_i, 2) polyline each."""
        s = self.lane_start
        return [self.lane_xy_m[s[i]:s[i + 1]] for i in range(len(s) - 1)]

    def save(self, path: Path | str) -> Path:
        """Write to ``path`` atomically (:func:`rarl_safe._io.write_atomic`)."""
        path = Path(path)
        arrays: dict[str, np.ndarray] = {f.name: getattr(self, f.name) for f in fields(self)
                                         if f.name != "meta"}
        arrays["meta"] = np.array(json.dumps({**self.meta, "format_version": FORMAT_VERSION},
                                             sort_keys=True))

        def writer(tmp: Path) -> None:
            with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
                for name in sorted(arrays):
                    buf = io.BytesIO()
                    np.lib.format.write_array(buf, np.ascontiguousarray(arrays[name]),
                                              allow_pickle=False)
                    info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
                    info.compress_type = zipfile.ZIP_DEFLATED
                    zf.writestr(info, buf.getvalue())

        write_atomic(path, writer)
        return path


def load_recording(path: Path | str) -> Recording:
    """Read a recording written by :meth:`Recording.save`; a missing array or an unknown
    format version is an error naming the file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"recording {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            got = {name: data[name] for name in data.files}
    except (OSError, zipfile.BadZipFile, ValueError) as err:
        raise ValueError(f"{path} is not a recording (.npz): {err}") from err
    names = [f.name for f in fields(Recording)]
    missing = [n for n in names if n not in got]
    if missing:
        raise ValueError(f"{path} is not a recording: arrays {missing} missing")
    meta = json.loads(str(got["meta"].reshape(-1)[0]))
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path}: recording format version {meta.get('format_version')!r}, "
                         f"this version reads {FORMAT_VERSION}")
    return Recording(meta=meta, **{n: got[n] for n in names if n != "meta"})

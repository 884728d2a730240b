"""One table type for recorded trajectories, whatever file they came from."""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class ReplayFormatError(ValueError):
    """A malformed recording; the message names the file, the row (or element) and the
    column (or field)."""


@dataclass(frozen=True)
class Trajectories:
    """Rows = (vehicle, time step) states, sorted by step, then vehicle id. SI units;
    positions are the centre of the vehicle's rectangle in a local Cartesian frame."""

    vehicle_id: tuple[str, ...]
    step: NDArray[np.int64]
    """(S,) time step index (time = step * dt_s)."""
    x_m: FloatArray
    y_m: FloatArray
    heading_rad: FloatArray
    speed_mps: FloatArray
    accel_mps2: FloatArray
    length_m: FloatArray
    width_m: FloatArray
    lane: tuple[str, ...]
    """(S,) lane (lanelet id, NGSIM Lane_ID); "" where unknown."""
    dt_s: float
    source: str
    """The file it was read from."""
    scenario_type: str
    """What kind of road (e.g. "highway", "urban intersection"), from the file's tags."""
    tags: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        n = len(self.vehicle_id)
        for name in ("step", "x_m", "y_m", "heading_rad", "speed_mps", "accel_mps2", "length_m",
                     "width_m"):
            if np.shape(getattr(self, name)) != (n,):
                raise ValueError(f"Trajectories.{name} must have shape ({n},), got "
                                 f"{np.shape(getattr(self, name))}")
        if len(self.lane) != n:
            raise ValueError(f"Trajectories.lane must have {n} entries, got {len(self.lane)}")

    @property
    def n_rows(self) -> int:
        return len(self.vehicle_id)

    @property
    def time_s(self) -> FloatArray:
        return np.asarray(self.step * self.dt_s, dtype=float)

    def steps(self) -> NDArray[np.int64]:
        """The distinct time steps, ascending."""
        return np.unique(self.step)

    def rows_at(self, step: int) -> NDArray[np.int64]:
        """Row indices of the given step (sorted by vehicle id)."""
        lo, hi = np.searchsorted(self.step, [step, step + 1])
        return np.arange(lo, hi, dtype=np.int64)


def sorted_table(rows: dict[str, list[object]], *, dt_s: float, source: str,
                 scenario_type: str, tags: tuple[str, ...] = ()) -> Trajectories:
    """Build a :class:`Trajectories` from column lists in any row order; a (vehicle, step)
    pair given twice raises :class:`ReplayFormatError`."""
    ids = [str(v) for v in rows["vehicle_id"]]
    step = np.asarray(rows["step"], dtype=np.int64)
    order = np.lexsort((np.asarray(ids), step))
    key = [(step[i], ids[i]) for i in order]
    for a, b in pairwise(key):
        if a == b:
            raise ReplayFormatError(f"{source}: vehicle {a[1]} has two states at step {a[0]}")
    pick = [ids[i] for i in order]

    def col(name: str) -> FloatArray:
        return np.asarray(rows[name], dtype=float)[order]

    return Trajectories(
        vehicle_id=tuple(pick), step=step[order], x_m=col("x_m"), y_m=col("y_m"),
        heading_rad=col("heading_rad"), speed_mps=col("speed_mps"), accel_mps2=col("accel_mps2"),
        length_m=col("length_m"), width_m=col("width_m"),
        lane=tuple(str(rows["lane"][i]) for i in order), dt_s=dt_s, source=source,
        scenario_type=scenario_type, tags=tags)

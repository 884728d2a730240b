"""Per-vehicle state that follows vehicle ids while vehicles appear and vanish."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

IntArray = NDArray[np.int64]


def realign(old_ids: Sequence[str], new_ids: Sequence[str]) -> tuple[IntArray, IntArray, IntArray]:
    """Map the rows of the previous step's state onto this step's vehicles.

    Returns ``(kept_new, kept_old, fresh)``: row ``kept_old[k]`` of the old state becomes row
    ``kept_new[k]`` of the new one; rows ``fresh`` of the new state are vehicles not seen in the
    previous step (they start from the prior). Vehicles absent now are dropped: a vehicle that
    leaves and comes back under the same id starts afresh, since nothing was observed meanwhile.
    """
    old_row = {vid: i for i, vid in enumerate(old_ids)}
    kept_new: list[int] = []
    kept_old: list[int] = []
    fresh: list[int] = []
    for i, vid in enumerate(new_ids):
        j = old_row.get(vid)
        if j is None:
            fresh.append(i)
        else:
            kept_new.append(i)
            kept_old.append(j)
    as_int = np.int64
    return (np.array(kept_new, dtype=as_int), np.array(kept_old, dtype=as_int),
            np.array(fresh, dtype=as_int))

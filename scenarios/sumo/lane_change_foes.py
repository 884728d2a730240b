"""Foes that can still change onto a conflicting lane: a human beside a conflicting path.

The bridge takes a vehicle's junction path from the lane it is on (or its next link). A human
on one lane of a multi-lane junction edge, or on the approach lane that leads onto one, can
change to the adjacent lane of that edge later, inside the junction or just before it, and so
onto a path that conflicts with a controlled vehicle's, after that vehicle's gap test had
passed (roundabout-v0, heavy, ``sumo`` + shield, seed 31337, t = 720.9 s: ``E_in.124`` on the
inner ring path ``:rW_2_1``, no conflict with the entry path ``:rW_4_0``, changed to
``:rW_2_0`` inside the junction at t = 719.4 s, past the commit point of the entering AV
``W_in.138``; they met at the merge; docs/liveness.md).

For a controlled ego whose link has no priority, still before its junction, every human foe
with a path is therefore also a foe on the *adjacent lanes of its path's edge*
(:func:`parallel_paths`), at the same distance from the start of that lane (scaled by the two
lanes' lengths). Such a *shadow* pair gets the yield gate's worst-case gap test; when it
fails and the ego can still stop before its obstacle (``v**2 / (2 EGO_BRAKE_MPS2)``), a
``CONFLICT`` row at the stop line's side of the path's first conflict point, as for a real
pair (:func:`shadow_rows`). A shadow pair gets no row once the ego cannot stop for it (it had
passed the test, or the foe appeared late): the rule adds waiting, never a row inside a
stopping distance. Shadow pairs are not reported as conflicts (the shield's conflict rule
keeps the real ones).
"""

from __future__ import annotations

import numpy as np

from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.netinfo import NetInfo
from scenarios.sumo.scene import ObstacleRows


def parallel_paths(net: NetInfo) -> list[list[int]]:
    """Per path code: the codes of the paths on the adjacent lanes (index +-1) of its
    internal edge."""
    out: list[list[int]] = []
    for p in net.path_ids:
        edge, _, idx = p.rpartition("_")
        near: list[int] = []
        if idx.isdigit():
            for k in (int(idx) - 1, int(idx) + 1):
                code = net.path_index.get(f"{edge}_{k}")
                if code is not None:
                    near.append(code)
        out.append(near)
    return out


def shadow_pairs(parallel: list[list[int]], ego: np.ndarray, foe: np.ndarray,
                 code: np.ndarray, d0: np.ndarray, controlled: np.ndarray, prio: np.ndarray,
                 lane_len_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(ego index, foe index, foe's shadow path code, foe's ``d0`` on it) for every controlled
    ``ego`` without priority still before its junction and every human ``foe`` on a path with
    adjacent lanes. ``lane_len_m`` (P,) is each path lane's length."""
    egos = ego[~prio[ego] & (d0[ego] > 0.0)]
    humans = foe[~controlled[foe]]
    ei: list[int] = []
    fj: list[int] = []
    sc: list[int] = []
    sd: list[float] = []
    if egos.size == 0 or humans.size == 0:
        return (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64),
                np.zeros(0, dtype=np.int64), np.zeros(0))
    for j in humans.tolist():
        c = int(code[j])
        for s in parallel[c]:
            d = float(d0[j])
            if d < 0.0 and lane_len_m[c] > 0.0:  # inside: the same share of the lane
                d = d * float(lane_len_m[s]) / float(lane_len_m[c])
            for i in egos.tolist():
                ei.append(i)
                fj.append(j)
                sc.append(s)
                sd.append(d)
    return (np.array(ei, dtype=np.int64), np.array(fj, dtype=np.int64),
            np.array(sc, dtype=np.int64), np.array(sd, dtype=float))


def shadow_rows(net: NetInfo, ei: np.ndarray, fj: np.ndarray, shadow_code: np.ndarray,
                shadow_d0: np.ndarray, code: np.ndarray, d0: np.ndarray, speed: np.ndarray,
                length: np.ndarray, clearance_m: np.ndarray, foe_arrival_s: np.ndarray,
                ego_arrival_s: np.ndarray, stop_m: np.ndarray, stop_needed_m: np.ndarray,
                yield_horizon_s: float, rows: ObstacleRows) -> int:
    """Add a ``CONFLICT`` row for every shadow pair (:func:`shadow_pairs`) whose worst-case
    gap test fails and whose ego can still stop before its obstacle ``stop_m`` (it needs
    ``stop_needed_m``); return how many rows were added. Per pair: ``clearance_m`` past the
    point, ``foe_arrival_s`` (worst-case foe) and ``ego_arrival_s`` (ego clear of the point)."""
    if ei.size == 0:
        return 0
    df = shadow_d0 + net.conf_s_foe[code[ei], shadow_code]
    de = d0[ei] + net.conf_s_ego[code[ei], shadow_code]
    valid = ~np.isnan(de) & (de >= 0.0) & (df + length[fj] + clearance_m >= 0.0)
    late = foe_arrival_s < ego_arrival_s + yield_horizon_s
    add = valid & late & (stop_m >= stop_needed_m)
    k = int(add.sum())
    if k:
        rows.extend(np.stack([ei[add], np.full(k, -1)], axis=1), np.maximum(stop_m[add], 0.0),
                    ObstacleKind.CONFLICT)
    return k

"""One order of passage for circular waits between controlled vehicles at junction conflicts.

The bridge's yield rules (:mod:`scenarios.sumo.junctions`) decide each (ego, foe) pair on its
own; decisions that each look right can wait in a circle: A yields to B, B to C, C to A, all
standing, and with teleport off nobody ever moves again (docs/liveness.md). Where every
vehicle of such a cycle is controlled (the bridge can hold each of them), one total order
picks who goes: the time the vehicle entered its junction (``inf`` while it approaches),
then its id. :func:`release_yield_cycles` finds the cycles of the *wait-for* graph (ego ->
foe for every shown yield between two standing controlled vehicles, the foe itself held by a
shown yield) and, in each, lets the first vehicle in that order go whose every shown yield
points into the cycle and whose foes in it can be held for it (the reverse pair is known):
its yields are dropped, and those foes yield to it instead. They are standing outside their
conflict points, so the new obstacle (``CONFLICT_MARGIN_M`` before the point, or the stop line)
lies ahead of them and a standing vehicle can obey it. Humans are never in such a cycle:
the bridge cannot hold them (SUMO drives them), so a cycle through a human is left alone.

The commonest cycle seen (roundabout, heavy, ``idm``: docs/liveness.md) has a human in it
and needs no release: an AV standing in the entry, across the ring lane, yields to a ring
car that queues behind another ring car whose leader is the AV. A foe that *follows the
ego* through a chain of leaders (:func:`follows_through`) cannot reach the conflict point
before the ego has moved on, so the ego does not yield to it (the bridge's rule for a
direct leader, extended along the queue).
"""

from __future__ import annotations

import numpy as np

from scenarios.sumo.deadlock import strong_components

STANDING_MPS = 0.5
FOLLOW_DEPTH = 16  # leader hops searched from a foe for the ego (a queue's length)


def release_yield_cycles(ids: list[str], ei: np.ndarray, fj: np.ndarray, y: np.ndarray,
                         show: np.ndarray, controlled: np.ndarray, speed: np.ndarray,
                         t_in: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``y`` / ``show`` (per pair ``(ei, fj)``) with the circular waits broken (module
    docstring); vehicle-indexed ``controlled``, ``speed``, ``t_in``."""
    shown = np.flatnonzero(show)
    if shown.size < 2:
        return y, show
    standing = controlled & (speed < STANDING_MPS)
    held = np.zeros(len(ids), dtype=bool)
    held[ei[shown]] = True
    wait = [k for k in shown.tolist() if standing[ei[k]] and standing[fj[k]] and held[fj[k]]]
    if len(wait) < 2:
        return y, show
    adj: dict[str, list[tuple[str, str]]] = {}
    for k in wait:
        adj.setdefault(ids[ei[k]], []).append((ids[fj[k]], "yield"))
    comps = strong_components(adj)
    if not comps:
        return y, show
    index = {v: i for i, v in enumerate(ids)}
    pair_of = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(ei.tolist(), fj.tolist(),
                                                                   strict=True))}
    waits = set(wait)
    y, show = y.copy(), show.copy()
    for members in comps:
        order = sorted(members, key=lambda v: (float(t_in[index[v]]), v))
        for vid in order:
            r = index[vid]
            mine = [k for k in shown.tolist() if ei[k] == r]
            back = [pair_of.get((int(fj[k]), r)) for k in mine]
            if all(k in waits and ids[fj[k]] in members for k in mine) and None not in back:
                for k, kb in zip(mine, back, strict=True):
                    assert kb is not None
                    y[k] = show[k] = False
                    y[kb] = show[kb] = True
                break
    return y, show


def follows_through(following: np.ndarray, foe: np.ndarray, ego: np.ndarray,
                    depth: int = FOLLOW_DEPTH) -> np.ndarray:
    """(P,) whether the ego ``ego[k]`` is reached from ``foe[k]`` along leader rows
    (``following`` (F, 2) [follower, leader], leader -1 rows ignored): the foe's leader, its
    leader, ... up to ``depth`` hops."""
    out = np.zeros(len(foe), dtype=bool)
    if following.size == 0 or len(foe) == 0:
        return out
    leaders: dict[int, list[int]] = {}
    for f, ld in following[following[:, 1] >= 0].tolist():
        leaders.setdefault(f, []).append(ld)
    for k, (j, e) in enumerate(zip(foe.tolist(), ego.tolist(), strict=True)):
        frontier, seen = [j], {j}
        for _ in range(depth):
            nxt = [ld for v in frontier for ld in leaders.get(v, ()) if ld not in seen]
            if not nxt:
                break
            if e in nxt:
                out[k] = True
                break
            seen.update(nxt)
            frontier = nxt
    return out

"""Constructed circular waits at conflict zones (docs/liveness.md): the shield resolves them
by one total order and no two vehicles are ever in a zone together."""

from __future__ import annotations

import numpy as np
import pytest

from rarl_safe.shield import FIRST_COME, ConflictRelations, Scene, Shield, ShieldConfig
from rarl_safe.shield.conflict import release_cycles, yield_obstacles

CFG = ShieldConfig()
LENGTH_M = 4.5
ZONE_M = 5.0


def _drive(zones: list[tuple[int, int, float, float]], priority: list[int], n: int,
           steps: int = 600) -> tuple[np.ndarray, int]:
    """Vehicles 0..n-1 on straight paths from s = 0, every one proposing 2 m/s² all the time;
    ``zones`` (i, j, start on i's path, start on j's path): where the paths of i and j cross
    (``ZONE_M`` long on each). Returns the final positions and the steps with two vehicles
    of a zone inside it at once."""
    s, v = np.zeros(n), np.zeros(n)
    shield = Shield(CFG)
    pairs = np.array([(i, j) for i, j, _, _ in zones], dtype=np.int64)
    start = np.array([(a, b) for _, _, a, b in zones], dtype=float)
    overlaps = 0
    for _ in range(steps):
        entry = start - s[pairs]
        exit_ = entry + ZONE_M + LENGTH_M
        live = (exit_ > 0.0).all(axis=1)  # a relation ends once one of them has left the zone
        scene = Scene(v, np.ones(n, bool), np.zeros((0, 2), np.int64), [],
                      conflicts=ConflictRelations(pairs[live], entry[live], exit_[live],
                                                  np.asarray(priority)[live]))
        out = shield.filter(scene, accel_mps2=np.full(n, 2.0), risk=np.zeros(n))
        a = np.asarray(out.accel_mps2)
        v_new = np.clip(v + a * CFG.dt_s, 0.0, CFG.speed_max_mps)
        s += 0.5 * (v + v_new) * CFG.dt_s
        v = v_new
        inside = (s[pairs] > start) & (s[pairs] - LENGTH_M < start + ZONE_M)
        overlaps += int(np.count_nonzero(inside.all(axis=1)))
    return s, overlaps


def test_a_ring_of_roundabout_entries_each_giving_way_to_the_next_is_resolved() -> None:
    # vehicle k meets k+1 first (at 10 m on its path), then k-1 (at 20 m); every relation
    # gives k+1 priority over k: each waits for the next, around the ring
    n = 4
    zones = [(k, (k + 1) % n, 10.0, 20.0) for k in range(n)]
    rel = ConflictRelations([(i, j) for i, j, _, _ in zones], [[10.0, 20.0]] * n,
                            [[10.0 + ZONE_M, 20.0 + ZONE_M]] * n, [1] * n)
    stops, _, _ = yield_obstacles(rel, np.zeros(n), np.ones(n, bool), np.zeros(n), CFG)
    assert set(rel.pairs[stops].tolist()) == {1, 2, 3}  # all but one stop: vehicle 0 goes
    s, overlaps = _drive(zones, [1] * n, n)
    assert overlaps == 0
    assert (s > 20.0 + ZONE_M + LENGTH_M).all(), s  # everyone got through both zones


def test_four_vehicles_at_a_four_way_conflict_pass_one_after_another() -> None:
    # every pair's paths cross; each vehicle meets the others at 10, 15 and 20 m in turn
    n = 4
    zones = []
    for i in range(n):
        for j in range(i + 1, n):
            zones.append((i, j, 10.0 + 5.0 * ((j - i - 1) % 3), 10.0 + 5.0 * ((i - j - 1) % 3)))
    for prio in (FIRST_COME, 1, 0):
        s, overlaps = _drive(zones, [prio] * len(zones), n)
        assert overlaps == 0
        assert (s > 20.0 + ZONE_M + LENGTH_M).all(), (prio, s)


def test_release_needs_every_wait_inside_the_cycle() -> None:
    # 0 waits for 1 and 1 for 0 (two relations), but 0 also waits for 2, stopped for a
    # human (3): 0 may not go; 1 (its only wait is 0) goes, 0 stops for it
    pairs = np.array([[0, 1], [1, 0], [0, 2], [2, 3]])
    stops = np.array([[True, False], [True, False], [True, False], [True, False]])
    ctrl = np.array([True, True, True, False])[pairs]
    committed = np.zeros((4, 2), bool)
    entry = np.array([[5.0, 6.0], [6.0, 5.0], [5.0, 9.0], [9.0, 30.0]])
    out = release_cycles(pairs, stops, ctrl, committed, entry)
    assert out.tolist() == [[True, False], [False, True], [True, False], [True, False]]
    # a committed vehicle is not held: nothing to release
    assert (release_cycles(pairs, stops, ctrl, np.ones((4, 2), bool), entry) == stops).all()


@pytest.mark.parametrize("n", [2, 3, 5])
def test_rings_of_every_size_leave_exactly_one_going(n: int) -> None:
    rel = ConflictRelations([(k, (k + 1) % n) for k in range(n)], [[8.0, 8.0]] * n,
                            [[18.0, 18.0]] * n, [1] * n)
    stops, _, _ = yield_obstacles(rel, np.zeros(n), np.ones(n, bool), np.zeros(n), CFG)
    stopped = set(rel.pairs[stops].tolist())
    assert len(stopped) == n - 1 and 0 not in stopped  # the first in the order goes

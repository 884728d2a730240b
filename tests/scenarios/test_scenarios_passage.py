"""The bridge's order of passage for circular waits (scenarios/sumo/passage.py), no SUMO."""

from __future__ import annotations

import numpy as np

from scenarios.sumo.passage import release_yield_cycles

IDS = ["a", "b", "c", "h"]


def _pairs(shown: list[tuple[int, int]], others: list[tuple[int, int]]
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    allp = shown + others
    ei = np.array([p[0] for p in allp])
    fj = np.array([p[1] for p in allp])
    show = np.array([True] * len(shown) + [False] * len(others))
    return ei, fj, show


def test_three_controlled_vehicles_waiting_in_a_circle_let_the_first_go() -> None:
    ei, fj, show = _pairs([(0, 1), (1, 2), (2, 0)], [(1, 0), (2, 1), (0, 2)])
    ctrl = np.array([True, True, True, False])
    speed = np.zeros(4)
    t_in = np.array([np.inf, 12.0, np.inf, np.inf])  # b entered its junction first
    y, sh = release_yield_cycles(IDS, ei, fj, show.copy(), show.copy(), ctrl, speed, t_in)
    got = {(IDS[a], IDS[b]) for a, b, s in zip(ei, fj, sh, strict=True) if s}
    # b goes (entered first): its yield to c is dropped, c yields to b instead
    assert got == {("a", "b"), ("c", "a"), ("c", "b")}
    assert (y == sh).all()
    # ties (nobody inside): by id, a goes
    y, sh = release_yield_cycles(IDS, ei, fj, show.copy(), show.copy(), ctrl, speed,
                                 np.full(4, np.inf))
    assert {(IDS[a], IDS[b]) for a, b, s in zip(ei, fj, sh, strict=True) if s} == {
        ("b", "a"), ("b", "c"), ("c", "a")}


def test_cycles_through_a_human_or_a_moving_vehicle_are_left_alone() -> None:
    ei, fj, show = _pairs([(0, 1), (1, 3), (3, 0)], [(1, 0), (0, 3)])
    ctrl = np.array([True, True, True, False])  # h (3) is human: SUMO drives it
    _y, sh = release_yield_cycles(IDS, ei, fj, show.copy(), show.copy(), ctrl, np.zeros(4),
                                 np.full(4, np.inf))
    assert (sh == show).all()
    ei, fj, show = _pairs([(0, 1), (1, 0)], [])
    speed = np.array([0.0, 3.0, 0.0, 0.0])  # b still rolls: not a standstill
    _y, sh = release_yield_cycles(IDS, ei, fj, show.copy(), show.copy(), ctrl, speed,
                                 np.full(4, np.inf))
    assert (sh == show).all()


def test_a_vehicle_that_also_waits_outside_the_cycle_is_skipped_for_the_next() -> None:
    # a and b wait for each other; a also waits for c, which stands for the human h
    ei, fj, show = _pairs([(0, 1), (1, 0), (0, 2), (2, 3)], [])
    ctrl = np.array([True, True, True, False])
    _y, sh = release_yield_cycles(IDS, ei, fj, show.copy(), show.copy(), ctrl, np.zeros(4),
                                 np.full(4, np.inf))
    # a may not go (c holds it); b goes and a yields to it
    assert {(IDS[a], IDS[b]) for a, b, s in zip(ei, fj, sh, strict=True) if s} == {
        ("a", "b"), ("a", "c"), ("c", "h")}


def test_a_foe_queued_behind_the_ego_is_found_along_the_queue() -> None:
    from scenarios.sumo.passage import follows_through

    # 3 follows 2 follows 1 follows 0 (the ego); 4 follows nobody; a -1 row is no leader
    rows = np.array([[3, 2], [2, 1], [1, 0], [4, -1]])
    got = follows_through(rows, np.array([3, 1, 4, 0]), np.array([0, 0, 0, 3]))
    assert got.tolist() == [True, True, False, False]
    assert not follows_through(rows, np.array([3]), np.array([0]), depth=2).any()

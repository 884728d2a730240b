"""Pedestrian-crossing obstacles (scenarios/sumo/pedestrians.py): people on a crossing and
people about to step onto it from a walking area."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from scenarios.registry import get_spec
from scenarios.sumo.context import ObstacleKind
from scenarios.sumo.netinfo import load_netinfo
from scenarios.sumo.pedestrians import (
    PED_WINDOW_M,
    crossing_entries,
    pedestrian_rows,
    people_near_crossings,
)
from scenarios.sumo.scene import ObstacleRows


def _fake_sumo(on_edge: dict[str, list[str]], lane_pos: dict[str, float],
               next_edge: dict[str, str]) -> SimpleNamespace:
    return SimpleNamespace(
        edge=SimpleNamespace(getLastStepPersonIDs=lambda e: on_edge.get(e, [])),
        person=SimpleNamespace(getLanePosition=lambda p: lane_pos[p],
                               getNextEdge=lambda p: next_edge.get(p, "")))


def test_every_walking_area_of_the_intersection_leads_onto_its_crossings_at_the_near_end() -> None:
    spec = get_spec("intersection-v0")
    entries = crossing_entries(spec.net_file)
    net = load_netinfo(spec.net_file)
    assert net.crossing_entries == entries
    # four corners, each between two crossings; each crossing reached from both of its ends
    assert sorted(entries) == [":C_w0", ":C_w1", ":C_w2", ":C_w3"]
    ends: dict[str, set[float]] = {}
    for onto in entries.values():
        assert len(onto) == 2
        for cid, e in onto.items():
            ends.setdefault(cid, set()).add(e.pos_m)
            assert e.tls == "C" and e.link_index >= 0
    assert ends == {c: {0.0, net.lane_length[f"{c}_0"]} for c in net.crossing_edges}
    # the walking area of the 111.2-s collision: :C_w3 holds the west end (x = -7) of :C_c2
    assert entries[":C_w3"][":C_c2"].pos_m == 0.0


def test_a_person_about_to_step_on_counts_at_the_entry_end_unless_the_light_is_red() -> None:
    spec = get_spec("intersection-v0")
    net = load_netinfo(spec.net_file)
    link = net.crossing_entries[":C_w3"][":C_c2"].link_index
    sumo = _fake_sumo({":C_w3": ["p.waits", "p.leaves"], ":C_c0": ["p.on"]},
                      {"p.waits": 2.0, "p.leaves": 1.0, "p.on": 6.5},
                      {"p.waits": ":C_c2", "p.leaves": "C2S"})
    green = "G" * 20
    got = people_near_crossings(sumo, net.crossing_edges, net.crossing_entries,
                                lambda tls: green)
    assert set(got) == {":C_c2", ":C_c0"}
    np.testing.assert_array_equal(got[":C_c2"], [0.0])  # at the end it steps onto
    np.testing.assert_array_equal(got[":C_c0"], [6.5])  # on the crossing: where it is
    red = green[:link] + "r" + green[link + 1:]
    got = people_near_crossings(sumo, net.crossing_edges, net.crossing_entries,
                                lambda tls: red)
    assert set(got) == {":C_c0"}  # it waits for its light


def test_the_crossing_is_an_obstacle_at_its_near_edge_when_a_person_is_near_the_path() -> None:
    crossings = {":P_0": [(":X", 7.5, 1.0)]}  # near edge 7.5 m into the path, point 1 m in
    ego, code, d0 = np.array([0]), np.array([0]), np.array([3.0])
    for peds, expect in (([0.0], [10.5]), ([1.0 + PED_WINDOW_M + 0.1], []), ([], [])):
        rows = ObstacleRows()
        pedestrian_rows({":X": np.array(peds)} if peds else {}, crossings, (":P_0",),
                        ego, code, d0, rows, lookahead_m=50.0)
        assert rows.gaps == expect
        assert all(k == int(ObstacleKind.PEDESTRIAN) for k in rows.kinds)
    rows = ObstacleRows()  # front already past the near edge: no row (it is on the crossing)
    pedestrian_rows({":X": np.array([0.0])}, crossings, (":P_0",), ego, code,
                    np.array([-8.0]), rows, lookahead_m=50.0)
    assert rows.gaps == []

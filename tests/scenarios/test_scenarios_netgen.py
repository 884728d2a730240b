from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from scenarios import netgen
from scenarios.registry import get_spec
from scenarios.sumo.netinfo import first_intersection, load_netinfo


def test_committed_nets_match_regeneration(tmp_path: Path) -> None:
    try:
        netgen.find_netconvert()
    except FileNotFoundError:
        pytest.skip("netconvert (eclipse-sumo, dev extra) not installed")
    for name in netgen.NETWORK_OPTIONS:
        out = netgen.generate(name, tmp_path)
        fresh = netgen.strip_header(out.read_text())
        committed = netgen.strip_header(netgen.net_path(name).read_text())
        assert fresh == committed, f"{name}: run `python -m scenarios.netgen` and commit"


def test_first_intersection() -> None:
    a = np.array([[0.0, 0.0], [10.0, 0.0]])
    b = np.array([[5.0, -5.0], [5.0, 5.0]])
    hit = first_intersection(a, b)
    assert hit is not None and np.allclose(hit, (5.0, 5.0))
    assert first_intersection(a, a + np.array([0.0, 1.0])) is None


def test_intersection_geometry() -> None:
    net = load_netinfo(get_spec("intersection-v0").net_file)
    assert len(net.crossing_edges) == 4
    assert all(net.crossings[p] for p in net.path_shape)  # every turn crosses a crossing
    n_conf = sum(len(v) for v in net.conflicts.values())
    assert n_conf > 50
    # conflicts are symmetric: a crosses b <=> b crosses a
    for a, rows in net.conflicts.items():
        for b, _, _ in rows:
            assert any(x == a for x, _, _ in net.conflicts[b])


def test_net_features() -> None:
    txt = get_spec("intersection-v0").net_file.read_text()
    assert 'state="rrrrrrrrrrrrrrrrrrrr"' in txt  # all-red interval
    assert 'function="crossing"' in txt and 'function="walkingarea"' in txt
    assert "<roundabout " in get_spec("roundabout-v0").net_file.read_text()
    hw = load_netinfo(get_spec("highway-merge-v0").net_file)
    assert hw.lane_length["hw_acc_0"] > 200 and "hw_acc_3" in hw.lane_length

"""Every junction of every network: SUMO's foe matrix against the bridge's junction model
(scenarios/sumo/foes.py): no pair of foe links that the bridge does not cover."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

pytest.importorskip("sumolib")

from scenarios.registry import get_spec, list_scenarios
from scenarios.sumo.foes import SEPARATION_M, _chain, classify, foe_pairs
from scenarios.sumo.netinfo import _resample, first_intersection, load_netinfo


@pytest.mark.parametrize("scenario", list_scenarios())
def test_no_foe_link_pair_is_unknown_to_the_bridge(scenario: str) -> None:
    spec = get_spec(scenario)
    info = load_netinfo(spec.net_file)
    pairs = foe_pairs(spec.net_file)
    kinds = Counter(classify(info, p) for p in pairs)
    unknown = [p for p in pairs if classify(info, p) == "unknown"]
    assert unknown == [], f"{scenario}: SUMO foes the bridge does not cover: {unknown[:5]}"
    if scenario != "highway-merge-v0":  # the merge is a lane addition: no foe links at all
        assert kinds["conflict"] > 0, kinds


def test_classification_detects_a_missing_conflict() -> None:
    """Remove one conflict from the bridge's tables: its SUMO foe pair becomes unknown."""
    spec = get_spec("roundabout-v0")
    info = load_netinfo(spec.net_file)
    pair = next(p for p in foe_pairs(spec.net_file) if classify(info, p) == "conflict")
    lanes = set(_chain(info, pair.via_a)) | set(_chain(info, pair.via_b))
    for lane in lanes:
        info.conflicts[lane] = [c for c in info.conflicts[lane] if c[0] not in lanes]
    assert classify(info, pair) == "unknown"


def test_foes_the_geometry_keeps_apart_are_conflicts_at_their_closest_approach() -> None:
    """SUMO's foes into adjacent lanes of one exit edge never cross, yet long turning vehicles
    sweep wider than their lanes: the bridge has them as conflicts at the closest approach."""
    spec = get_spec("intersection-v0")
    info = load_netinfo(spec.net_file)
    apart = []
    for p in foe_pairs(spec.net_file):
        if not (p.via_a and p.via_b) or p.from_a == p.from_b:
            continue
        a, b = info.path_shape[p.via_a], info.path_shape[p.via_b]
        if first_intersection(a, b) is None and np.linalg.norm(a[-1] - b[-1]) > 0.5:
            apart.append(p)
    assert len(apart) == 8  # the intersection's turns into adjacent lanes of one exit edge
    for p in apart:
        assert classify(info, p) == "conflict"
        s_a, s_b = next((sa, sb) for f, sa, sb in info.conflicts[p.via_a] if f == p.via_b)
        ra, rb = _resample(info.path_shape[p.via_a]), _resample(info.path_shape[p.via_b])
        d = np.linalg.norm(ra[:, None, :] - rb[None, :, :], axis=2)
        assert d.min() >= SEPARATION_M
        ka, kb = round(s_a / 0.25), round(s_b / 0.25)
        assert d[ka, kb] <= d.min() + 0.05 + 1e-9
        assert info.path_to[p.via_a].rsplit("_", 1)[0] == info.path_to[p.via_b].rsplit("_", 1)[0]

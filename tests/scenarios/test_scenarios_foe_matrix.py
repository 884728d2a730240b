"""Every junction of every network: SUMO's foe matrix against the bridge's junction model
(scenarios/sumo/foes.py): no pair of foe links that the bridge does not cover."""

from __future__ import annotations

from collections import Counter

import pytest

pytest.importorskip("sumolib")

from scenarios.registry import get_spec, list_scenarios
from scenarios.sumo.foes import SEPARATION_M, _chain, classify, foe_pairs
from scenarios.sumo.netinfo import _resample, load_netinfo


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


def test_separated_foes_stay_apart_by_more_than_any_vehicle_width() -> None:
    spec = get_spec("intersection-v0")
    info = load_netinfo(spec.net_file)
    sep = [p for p in foe_pairs(spec.net_file) if classify(info, p) == "separated"]
    assert sep, "the intersection's adjacent-lane foes (same exit edge) are expected here"
    for p in sep:
        a, b = _resample(info.path_shape[p.via_a]), _resample(info.path_shape[p.via_b])
        d = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2).min() ** 0.5
        assert d >= SEPARATION_M
        # SUMO's reason: both lead onto the same outgoing edge, in different lanes
        assert info.path_to[p.via_a].rsplit("_", 1)[0] == info.path_to[p.via_b].rsplit("_", 1)[0]

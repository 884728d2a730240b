"""SUMO's own foe matrix against the bridge's junction model: no conflict unknown to the bridge.

Every junction of a ``.net.xml`` carries SUMO's right-of-way logic: per pair of its links
(connections), whether they are *foes* (``<request foes=...>``, read through
``sumolib.net.Node.areFoes``). The bridge (:mod:`scenarios.sumo.netinfo`,
:mod:`scenarios.sumo.junctions`) derives its conflicts from the junction paths' geometry
instead. :func:`foe_pairs` lists SUMO's foe pairs and :func:`classify` says, for each, how the
bridge covers it:

* ``conflict``: the bridge has a crossing or merging conflict between the two paths
  (``NetInfo.conflicts``, either direction);
* ``same lane``: both links leave the same incoming lane: the bridge keeps the vehicle ahead
  as a leader until their paths are ``DIVERGE_WIDTH_M`` apart (``NetInfo.diverging``);
* ``crossing``: one link is a pedestrian crossing that the other path crosses
  (``NetInfo.crossings``), or both are pedestrian links;
* ``separated``: the two paths never come closer than ``SEPARATION_M`` (the widest vType
  of the scenarios, so two vehicles on their centrelines cannot touch): SUMO calls links
  into adjacent lanes of the same outgoing edge foes (its right-of-way is decided per edge
  pair), while the lanes themselves never overlap;
* ``unknown``: none of these: a place where the bridge could let two vehicles meet.

A *separated* pair is a conflict all the same: a long vehicle turning sweeps wider than its
lane (its body is straight, the path curves), and two of them turning into adjacent lanes have
touched (intersection, heavy, ``idm`` shielded, t = 290.6 s on ``:C_7_0``). So
:func:`add_separated_conflicts` (called by :func:`scenarios.sumo.netinfo.load_netinfo`) adds
each one to the bridge's tables at the two paths' point of closest approach: every foe pair
of SUMO's matrix is then a conflict, a crossing, or the same incoming lane.

A network passes when nothing is ``unknown`` (tests/scenarios/test_scenarios_foe_matrix.py
walks every junction of every network).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenarios.drivers import AV_PARAMS, TRUCK_PARAMS
from scenarios.sumo.netinfo import NetInfo, _resample

SEPARATION_M = max(float(TRUCK_PARAMS["width"]), float(AV_PARAMS["width"]))


@dataclass(frozen=True)
class FoePair:
    """Two links of one junction that SUMO's foe matrix calls foes."""

    junction: str
    link_a: int
    link_b: int
    via_a: str
    """Internal lane of link a's connection ("" for a walking-area / crossing link)."""
    via_b: str
    from_a: str
    """Incoming lane of link a."""
    from_b: str
    crossing_a: str
    """Crossing edge id if link a is a pedestrian crossing, else ""."""
    crossing_b: str


def foe_pairs(net_file: Path) -> list[FoePair]:
    """Every pair of foe links (SUMO's foe matrix) of every junction of ``net_file``."""
    import sumolib

    net = sumolib.net.readNet(str(net_file), withInternal=True,
                              withPedestrianConnections=True)
    out: list[FoePair] = []
    for node in net.getNodes():
        links: dict[int, list[tuple[str, str, str]]] = {}
        for con in node.getConnections():
            k = node.getLinkIndex(con)
            if k is None or k < 0:
                continue
            frm = con.getFromLane()
            to_edge = con.getTo()
            crossing = to_edge.getID() if to_edge.getFunction() == "crossing" else ""
            links.setdefault(k, []).append((con.getViaLaneID() or "", frm.getID(), crossing))
        for a in sorted(links):
            for b in sorted(links):
                if b <= a or not node.areFoes(a, b):
                    continue
                for va, fa, ca in links[a]:
                    for vb, fb, cb in links[b]:
                        out.append(FoePair(node.getID(), a, b, va, vb, fa, fb, ca, cb))
    return out


def classify(info: NetInfo, pair: FoePair) -> str:
    """How the bridge covers SUMO's foe pair (module docstring)."""
    if pair.crossing_a or pair.crossing_b:
        if pair.crossing_a and pair.crossing_b:
            return "crossing"  # two pedestrian links: no vehicle involved
        via, cid = (pair.via_b, pair.crossing_a) if pair.crossing_a else (pair.via_a,
                                                                          pair.crossing_b)
        if not via or not via.startswith(":") or via not in info.path_shape:
            return "crossing"  # a walking area link: pedestrians among themselves
        return ("crossing" if any(c == cid for c, _, _ in info.crossings.get(via, ()))
                else "unknown")
    if not pair.via_a or not pair.via_b:
        return "crossing"  # walking-area links (pedestrians only)
    if pair.from_a == pair.from_b:
        return "same lane"
    if _has_conflict(info, pair.via_a, pair.via_b):
        return "conflict"
    return "separated" if _min_distance_m(info, pair.via_a, pair.via_b) >= SEPARATION_M else (
        "unknown")


def _chain(info: NetInfo, via: str) -> list[str]:
    """The internal lanes of the path that starts at ``via`` (its head lane first)."""
    head_off = info.chain_offset.get(via, 0.0)
    return [p for p in info.path_shape if info.path_from.get(p) == info.path_from.get(via)
            and info.path_to.get(p) == info.path_to.get(via)
            and info.chain_offset.get(p, 0.0) >= head_off]


def _has_conflict(info: NetInfo, via_a: str, via_b: str) -> bool:
    lanes_a, lanes_b = set(_chain(info, via_a)), set(_chain(info, via_b))
    for a in lanes_a:
        if any(f in lanes_b for f, _, _ in info.conflicts.get(a, ())):
            return True
    return any(any(f in lanes_a for f, _, _ in info.conflicts.get(b, ())) for b in lanes_b)


def _min_distance_m(info: NetInfo, via_a: str, via_b: str) -> float:
    pa, pb = _resample(info.path_shape[via_a]), _resample(info.path_shape[via_b])
    return float(np.min(np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2)))


def add_separated_conflicts(info: NetInfo, net_file: Path) -> int:
    """Add SUMO's *separated* foe pairs to ``info.conflicts`` (both directions) at the first
    point of closest approach; returns how many pairs were added (``info`` must be
    densified again afterwards)."""
    added = 0
    for pair in foe_pairs(net_file):
        if classify(info, pair) != "separated":
            continue
        a, b = pair.via_a, pair.via_b
        pa, pb = _resample(info.path_shape[a]), _resample(info.path_shape[b])
        dist = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2)
        ia, ib = np.unravel_index(int(np.argmax(dist <= dist.min() + 0.05)), dist.shape)
        s_a, s_b = 0.25 * float(ia), 0.25 * float(ib)
        info.conflicts.setdefault(a, []).append((b, s_a, s_b))
        info.conflicts.setdefault(b, []).append((a, s_b, s_a))
        added += 1
    return added


def uncovered(info: NetInfo, net_file: Path) -> list[tuple[FoePair, str]]:
    """SUMO's foe pairs that the bridge does not cover (``unknown``)."""
    return [(p, k) for p in foe_pairs(net_file) if (k := classify(info, p)) == "unknown"]

"""Scenario registry: versioned ids, networks, routes, demand tables and measurement points.

Bump the ``-vN`` suffix of a scenario whenever its network, demand or dynamics change.
Everything here is plain data; nothing imports SUMO.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

NETWORKS_DIR = Path(__file__).resolve().parent / "networks"

DEMAND_LEVELS: tuple[str, ...] = ("low", "medium", "heavy")


@dataclass(frozen=True)
class Route:
    """A route from one entry: its edges and its share of that entry's demand."""

    id: str
    entry: str
    edges: tuple[str, ...]
    share: float


@dataclass(frozen=True)
class PedestrianWalk:
    """A pedestrian trip from a sidewalk edge to another (routed by SUMO over crossings)."""

    id: str
    from_edge: str
    to_edge: str
    share: float


@dataclass(frozen=True)
class ScenarioSpec:
    """Everything needed to build one scenario's SUMO world."""

    id: str
    family: str
    network: str
    description: str
    routes: tuple[Route, ...]
    # level -> entry edge -> vehicles per hour entering there
    demand_vph: dict[str, dict[str, float]]
    # edges whose lanes get an induction loop (measurement point) at ``loop_pos_m``
    measurement_edges: tuple[str, ...]
    loop_pos_m: float = 50.0
    # level -> pedestrians per hour over the whole junction
    pedestrian_pph: dict[str, float] = field(default_factory=dict)
    walks: tuple[PedestrianWalk, ...] = ()
    # edges of an on-ramp / acceleration lane ("merge") and of roundabout arms ("entry")
    merge_lanes: tuple[str, ...] = ()
    ring_edges: tuple[str, ...] = ()
    entry_edges: tuple[str, ...] = ()

    @property
    def net_file(self) -> Path:
        return NETWORKS_DIR / self.network / f"{self.network}.net.xml"

    @property
    def entries(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(r.entry for r in self.routes))

    def vph(self, demand: str) -> dict[str, float]:
        if demand not in self.demand_vph:
            raise ValueError(f"unknown demand {demand!r}; choose one of {DEMAND_LEVELS}")
        return self.demand_vph[demand]


def _highway_merge() -> ScenarioSpec:
    routes = (
        Route("main", "hw_in", ("hw_in", "hw_acc", "hw_out"), 1.0),
        Route("onramp", "ramp", ("ramp", "hw_acc", "hw_out"), 1.0),
    )
    return ScenarioSpec(
        id="highway-merge-v0",
        family="highway-merge",
        network="highway_merge",
        description="3-lane motorway (2 km) with a 1-lane on-ramp and a 250 m acceleration lane",
        routes=routes,
        demand_vph={
            "low": {"hw_in": 1500.0, "ramp": 300.0},
            "medium": {"hw_in": 3000.0, "ramp": 600.0},
            "heavy": {"hw_in": 4500.0, "ramp": 900.0},
        },
        measurement_edges=("hw_out",),
        loop_pos_m=300.0,
        merge_lanes=("ramp_0", "hw_acc_0"),
    )


_ARMS = ("N", "E", "S", "W")
# right-hand traffic, arms listed clockwise: from arm i, right = i-1... computed below
_TURN_SHARES = {"straight": 0.6, "left": 0.2, "right": 0.2}


def _turn_targets(i: int) -> dict[str, str]:
    """Arm reached from arm ``_ARMS[i]`` for each turn (arms are listed clockwise)."""
    return {
        "straight": _ARMS[(i + 2) % 4],
        "left": _ARMS[(i + 1) % 4],
        "right": _ARMS[(i + 3) % 4],
    }


def _intersection() -> ScenarioSpec:
    routes: list[Route] = []
    for i, arm in enumerate(_ARMS):
        for turn, dest in _turn_targets(i).items():
            routes.append(Route(f"{arm}_{turn}", f"{arm}2C", (f"{arm}2C", f"C2{dest}"),
                                _TURN_SHARES[turn]))
    walks: list[PedestrianWalk] = []
    for i, arm in enumerate(_ARMS):
        for j in (1, 2, 3):
            dest = _ARMS[(i + j) % 4]
            walks.append(PedestrianWalk(f"ped_{arm}{dest}", f"{arm}2C", f"C2{dest}", 1.0))
    per_entry = {"low": 200.0, "medium": 400.0, "heavy": 600.0}
    return ScenarioSpec(
        id="intersection-v0",
        family="intersection",
        network="intersection",
        description="4 arms x 2 lanes, fixed-time signal with all-red, sidewalks and crossings",
        routes=tuple(routes),
        demand_vph={lvl: {f"{a}2C": v for a in _ARMS} for lvl, v in per_entry.items()},
        measurement_edges=tuple(f"C2{a}" for a in _ARMS),
        loop_pos_m=60.0,
        pedestrian_pph={"low": 120.0, "medium": 300.0, "heavy": 600.0},
        walks=tuple(walks),
    )


_RING_ORDER = ("E", "N", "W", "S")  # counter-clockwise


def _roundabout() -> ScenarioSpec:
    routes: list[Route] = []
    shares = {1: 0.3, 2: 0.5, 3: 0.2}  # exits after 1 (right), 2 (straight), 3 (left) ring edges
    for i, arm in enumerate(_RING_ORDER):
        for k, share in shares.items():
            ring = tuple(
                f"ring_{_RING_ORDER[(i + j) % 4]}{_RING_ORDER[(i + j + 1) % 4]}" for j in range(k)
            )
            dest = _RING_ORDER[(i + k) % 4]
            routes.append(Route(f"{arm}_{k}", f"{arm}_in", (f"{arm}_in", *ring, f"{dest}_out"),
                                share))
    per_entry = {"low": 250.0, "medium": 500.0, "heavy": 750.0}
    return ScenarioSpec(
        id="roundabout-v0",
        family="roundabout",
        network="roundabout",
        description="2-lane ring (radius 25 m) with 4 two-lane arms",
        routes=tuple(routes),
        demand_vph={lvl: {f"{a}_in": v for a in _RING_ORDER} for lvl, v in per_entry.items()},
        measurement_edges=tuple(f"{a}_out" for a in _RING_ORDER),
        loop_pos_m=60.0,
        ring_edges=tuple(
            f"ring_{a}{_RING_ORDER[(i + 1) % 4]}" for i, a in enumerate(_RING_ORDER)
        ),
        entry_edges=tuple(f"{a}_in" for a in _RING_ORDER),
    )


SCENARIOS: dict[str, ScenarioSpec] = {
    s.id: s for s in (_highway_merge(), _intersection(), _roundabout())
}


def list_scenarios() -> list[str]:
    """The registered scenario ids, sorted."""
    return sorted(SCENARIOS)


def get_spec(scenario_id: str) -> ScenarioSpec:
    """The spec of ``scenario_id`` (e.g. ``"highway-merge-v0"``)."""
    try:
        return SCENARIOS[scenario_id]
    except KeyError:
        raise KeyError(f"unknown scenario {scenario_id!r}; known: {list_scenarios()}") from None


def demand_table() -> list[tuple[str, str, str, float]]:
    """Rows (scenario id, demand level, entry edge, veh/h) for docs and the CLI."""
    rows: list[tuple[str, str, str, float]] = []
    for sid in list_scenarios():
        spec = SCENARIOS[sid]
        for lvl in DEMAND_LEVELS:
            for entry, vph in spec.demand_vph[lvl].items():
                rows.append((sid, lvl, entry, vph))
    return rows


def scenario_table() -> list[tuple[str, str, str, tuple[float, ...]]]:
    """Rows of the scenarios-with-demand table: (scenario id, description, entry edge, veh/h
    at each level of ``DEMAND_LEVELS``), scenarios sorted, entries in spec order."""
    rows: list[tuple[str, str, str, tuple[float, ...]]] = []
    for sid in list_scenarios():
        spec = SCENARIOS[sid]
        for entry in spec.entries:
            rows.append((sid, spec.description, entry,
                         tuple(spec.demand_vph[lvl].get(entry, 0.0) for lvl in DEMAND_LEVELS)))
    return rows

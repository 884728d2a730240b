"""Seeded demand: explicit vehicles (Poisson arrivals per entry) and pedestrians as SUMO XML.

All randomness comes from one ``np.random.Generator``: arrival times, routes, which vehicles
are AVs (``av_share``) or trucks (``truck_share`` of the humans), and which human profile each
human gets. SUMO's own ``--seed`` (driver imperfection, departure speed deviation) is drawn
from the same generator by the bridge.

The traffic of a seed does not depend on the episode's length: ``duration_s`` only decides
where the arrivals stop. The generator gives a fixed number of draws (the human profiles, one
seed per entry and one for the pedestrians), whatever the duration, so the draws after it (the
SUMO seed) are the same; each entry's arrivals are cumulative exponential gaps from that
entry's own streams (times, routes, AV, truck, profile), so a longer run only appends
vehicles to a shorter one's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenarios._types import check_field_types
from scenarios.drivers import VType, av_type, human_profiles, truck_type
from scenarios.registry import DEMAND_LEVELS, ScenarioSpec

#: Plausible ranges of :class:`DemandConfig` (inclusive); outside them a value is a typo or a
#: unit error (minutes for seconds, a percentage for a share), not a traffic setting.
MAX_DURATION_S = 7 * 24 * 3600.0
MAX_PROFILES = 100


@dataclass(frozen=True)
class DemandConfig:
    """What traffic to draw for one episode. Types are strict (a string or a bool where a number
    belongs is an error naming the field); ranges as documented per field."""

    demand: str = "medium"
    """Demand level, one of ``DEMAND_LEVELS`` (``low``, ``medium``, ``heavy``)."""
    av_share: float = 0.3
    """Share of the drawn vehicles that are AVs (controlled), in [0, 1]."""
    truck_share: float = 0.1
    """Share of the human-driven vehicles that are trucks, in [0, 1]."""
    duration_s: float = 3600.0
    """Simulated seconds during which vehicles arrive, in (0, 604 800] (at most a week)."""
    n_profiles: int = 6
    """Number of human driver profiles, cautious to aggressive, in [1, 100]."""

    def __post_init__(self) -> None:
        check_field_types(self)
        if self.demand not in DEMAND_LEVELS:
            raise ValueError(f"DemandConfig.demand must be one of {DEMAND_LEVELS}, "
                             f"got {self.demand!r}")
        for name in ("av_share", "truck_share"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"DemandConfig.{name} must be in [0, 1], got {value!r}")
        if not 0.0 < self.duration_s <= MAX_DURATION_S:
            raise ValueError(f"DemandConfig.duration_s must be in (0, {MAX_DURATION_S:.0f}] s, "
                             f"got {self.duration_s!r}")
        if not 1 <= self.n_profiles <= MAX_PROFILES:
            raise ValueError(f"DemandConfig.n_profiles must be in [1, {MAX_PROFILES}], "
                             f"got {self.n_profiles!r}")


@dataclass(frozen=True)
class DemandSample:
    """The drawn demand: vehicles sorted by departure, and pedestrians."""

    vtypes: list[VType]
    vehicles: list[tuple[str, float, str, str]]  # (id, depart_s, route id, vtype id)
    persons: list[tuple[str, float, str, str]]  # (id, depart_s, from edge, to edge)

    @property
    def n_av(self) -> int:
        return sum(1 for v in self.vehicles if v[3] == "av")


#: Exponential gaps drawn per block (any size gives the same sequence; blocks bound memory).
_GAP_BLOCK = 256


def _poisson_times(rng: np.random.Generator, rate_per_s: float, duration_s: float) -> np.ndarray:
    """Arrival times of a Poisson process in [0, duration_s): cumulative exponential gaps, so
    that the arrivals of a shorter duration are a prefix of a longer one's."""
    if rate_per_s <= 0:
        return np.zeros(0)
    blocks: list[np.ndarray] = []
    t = 0.0
    while t < duration_s:
        times = t + np.cumsum(rng.exponential(1.0 / rate_per_s, _GAP_BLOCK))
        blocks.append(times)
        t = float(times[-1])
    times = np.concatenate(blocks)
    return times[times < duration_s]


def _streams(seed: int) -> dict[str, np.random.Generator]:
    """Independent generators of one entry, one per quantity drawn per vehicle."""
    names = ("times", "route", "av", "truck", "profile")
    return {name: np.random.default_rng([seed, k]) for k, name in enumerate(names)}


def sample_demand(spec: ScenarioSpec, cfg: DemandConfig, rng: np.random.Generator) -> DemandSample:
    """Draw the vehicles and pedestrians of one episode."""
    humans = human_profiles(rng, cfg.n_profiles)
    vtypes = [*humans, truck_type(), av_type()]
    vehicles: list[tuple[str, float, str, str]] = []
    entries = spec.vph(cfg.demand)
    # a fixed number of draws, whatever the duration (see the module docstring)
    entry_seeds = rng.integers(0, 2**63 - 1, size=len(entries) + 1)
    for (entry, vph), entry_seed in zip(entries.items(), entry_seeds[:-1], strict=True):
        routes = [r for r in spec.routes if r.entry == entry]
        shares = np.array([r.share for r in routes], dtype=float)
        shares /= shares.sum()
        streams = _streams(int(entry_seed))
        times = _poisson_times(streams["times"], vph / 3600.0, cfg.duration_s)
        n = times.size
        route_idx = streams["route"].choice(len(routes), size=n, p=shares)
        is_av = streams["av"].random(n) < cfg.av_share
        is_truck = streams["truck"].random(n) < cfg.truck_share
        profile = streams["profile"].integers(0, len(humans), n)
        for k in range(n):
            if is_av[k]:
                vt = "av"
            elif is_truck[k]:
                vt = "truck"
            else:
                vt = humans[int(profile[k])].id
            vehicles.append((f"{entry}.{k}", float(times[k]), routes[int(route_idx[k])].id, vt))
    vehicles.sort(key=lambda v: (v[1], v[0]))
    persons: list[tuple[str, float, str, str]] = []
    pph = spec.pedestrian_pph.get(cfg.demand, 0.0)
    if spec.walks and pph > 0:
        streams = _streams(int(entry_seeds[-1]))
        times = _poisson_times(streams["times"], pph / 3600.0, cfg.duration_s)
        w = np.array([x.share for x in spec.walks], dtype=float)
        idx = streams["route"].choice(len(spec.walks), size=times.size, p=w / w.sum())
        for k in range(times.size):
            walk = spec.walks[int(idx[k])]
            persons.append((f"p.{k}", float(times[k]), walk.from_edge, walk.to_edge))
    return DemandSample(vtypes, vehicles, persons)


def route_xml(spec: ScenarioSpec, sample: DemandSample) -> str:
    """The ``.rou.xml`` text of a drawn demand (vehicles and persons merged by departure)."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>"]
    lines += [vt.xml() for vt in sample.vtypes]
    lines += [f'    <route id="{r.id}" edges="{" ".join(r.edges)}"/>' for r in spec.routes]
    items: list[tuple[float, str]] = []
    for vid, t, rid, vt in sample.vehicles:
        items.append((t, f'    <vehicle id="{vid}" type="{vt}" route="{rid}" depart="{t:.2f}" '
                         'departLane="best" departSpeed="max" departPos="base"/>'))
    for pid, t, src, dst in sample.persons:
        items.append((t, f'    <person id="{pid}" depart="{t:.2f}" departPos="random">'
                         f'<walk from="{src}" to="{dst}" arrivalPos="random"/></person>'))
    items.sort(key=lambda x: x[0])
    lines += [s for _, s in items]
    lines.append("</routes>")
    return "\n".join(lines) + "\n"


def write_routes(spec: ScenarioSpec, sample: DemandSample, path: Path) -> Path:
    path.write_text(route_xml(spec, sample))
    return path

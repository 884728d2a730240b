"""Collision records and throughput counters."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class CollisionEvent:
    """One collision as reported by SUMO (``simulation.getCollisions``).

    ``collider`` is SUMO's collider (for a rear-end: the follower); it is taken as at fault.
    ``background`` is True when no controlled vehicle is involved: such contacts among human
    vehicles (or humans and pedestrians) are counted apart from the AV metrics.
    """

    time_s: float
    collider: str
    victim: str
    collider_type: str
    victim_type: str
    kind: str  # SUMO's collision type: "collision", "frontal", "junction", "sharedLane", ...
    lane: str
    controlled_involved: bool
    controlled_at_fault: bool

    @property
    def background(self) -> bool:
        return not self.controlled_involved


@dataclass
class CollisionLog:
    """Collision events; a pair that stays in contact over consecutive steps (action ``warn``)
    is one event, recorded at its first step."""

    events: list[CollisionEvent] = field(default_factory=list)
    _active: set[tuple[str, str]] = field(default_factory=set)

    def record(self, time_s: float, raw: Iterable[Any],
               is_controlled: Callable[[str], bool]) -> int:
        n = 0
        now: set[tuple[str, str]] = set()
        for c in raw:
            key = (c.collider, c.victim)
            now.add(key)
            if key in self._active:
                continue
            ctrl_col = is_controlled(c.colliderType)
            ctrl_vic = is_controlled(c.victimType)
            self.events.append(CollisionEvent(
                time_s=time_s, collider=c.collider, victim=c.victim,
                collider_type=c.colliderType, victim_type=c.victimType, kind=c.type,
                lane=c.lane, controlled_involved=ctrl_col or ctrl_vic,
                controlled_at_fault=ctrl_col,
            ))
            n += 1
        self._active = now
        return n

    def counts(self) -> dict[str, int]:
        av = [e for e in self.events if e.controlled_involved]
        return {
            "total": len(self.events),
            "controlled_involved": len(av),
            "controlled_at_fault": sum(e.controlled_at_fault for e in av),
            "background": len(self.events) - len(av),
            "pedestrian": sum("PED" in e.victim_type.upper() for e in self.events),
        }


def loops_xml(loops: Iterable[tuple[str, str, float]]) -> str:
    """Additional-file text with one E1 induction loop per (id, lane, pos)."""
    lines = ["<additional>"]
    for lid, lane, pos in loops:
        lines.append(f'    <inductionLoop id="{lid}" lane="{lane}" pos="{pos:.2f}" '
                     'period="86400" file="NUL"/>')
    lines.append("</additional>")
    return "\n".join(lines) + "\n"

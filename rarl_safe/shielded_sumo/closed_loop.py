"""Closed loop in SUMO: careless controlled vehicles, optionally behind the shield.

The controlled vehicles propose random and aggressive actions (mostly full throttle, random
lane changes); with a shield every proposal passes through ``Shield.filter`` on the adapted
scene (:mod:`rarl_safe.shielded_sumo.adapter`) and the admitted commands are applied. Every
collision the bridge records is classified by :class:`FaultJudge` (docs/shield_sumo.md): a
controlled vehicle is *at fault* when it rear-ended, cut in (was hit from behind within the
manoeuvre window after its own lane change) or entered a conflict zone without priority (the
bridge last told it to yield to that foe, or reported no conflict with it at all).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.shield import RiskSchedule, Shield, ShieldConfig
from rarl_safe.shielded_sumo.adapter import SceneAdapter
from rarl_safe.shielded_sumo.platoon import proxy_risk
from scenarios.drivers import is_av_type
from scenarios.sumo.events import CollisionEvent
from scenarios.sumo.scene import Scene as BridgeScene
from scenarios.sumo.world import World

FloatArray = NDArray[np.float64]
SAME_LANE_KINDS = frozenset({"collision", "sharedLane"})
#: Largest minGap of the scenarios' vTypes (drivers.py: humans 1.5-3.0 m, trucks 3.0, AVs 2.0).
MAX_MIN_GAP_M = 3.0
STANDING_MPS = 0.1


def aggressive_proposal(
    rng: np.random.Generator,
    scene: BridgeScene,
    cfg: ShieldConfig,
    throttle_share: float = 0.7,
    lane_change_rate: float = 0.05,
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Per controlled vehicle: full throttle with probability ``throttle_share``, else a
    uniform acceleration; a random lane change (left or right) with ``lane_change_rate``."""
    n = scene.n
    full = rng.random(n) < throttle_share
    accel = np.where(
        full, cfg.accel_max_mps2, rng.uniform(cfg.accel_min_mps2, cfg.accel_max_mps2, n)
    )
    lc = np.where(rng.random(n) < lane_change_rate, rng.choice(np.array([-1, 1]), n), 0)
    return np.where(scene.controlled, accel, 0.0), np.where(scene.controlled, lc, 0).astype(
        np.int64
    )


@dataclass
class FaultJudge:
    """Remembers what the fault rules need (lane changes, the bridge's yield decisions) and
    classifies the bridge's collision events."""

    cut_in_window_s: float = 3.0
    lane: dict[str, tuple[str, int]] = field(default_factory=dict)
    changed_at: dict[str, float] = field(default_factory=dict)
    yields: dict[tuple[str, str], tuple[bool, float]] = field(default_factory=dict)
    speed: dict[str, float] = field(default_factory=dict)
    verdicts: list[dict[str, Any]] = field(default_factory=list)

    def observe(self, scene: BridgeScene) -> None:
        """Record lane changes (every vehicle) and the conflicts of the controlled ones."""
        t = scene.time_s
        idx = scene.lane_index.tolist()
        for vid, lane, k in zip(scene.ids, scene.lane_ids, idx, strict=True):
            road = lane.rpartition("_")[0]
            prev = self.lane.get(vid)
            if prev is not None and prev[0] == road and prev[1] != k:
                self.changed_at[vid] = t
            self.lane[vid] = (road, k)
        ids = scene.ids
        ctrl = scene.controlled_idx.tolist()
        self.speed = dict(zip([ids[i] for i in ctrl], scene.speed_mps[ctrl].tolist(), strict=True))
        for (e, f), y in zip(
            scene.conflicts.tolist(), scene.conflict_ego_yields.tolist(), strict=True
        ):
            self.yields[(ids[e], ids[f])] = (bool(y), t)

    def _told(self, ego: str, foe: str, t: float) -> bool | None:
        """The bridge's yield decision for (ego, foe) on the step before ``t``, if reported."""
        got = self.yields.get((ego, foe))
        return got[0] if got is not None and got[1] >= t - 0.25 else None

    def _cut_in(self, vid: str, t: float) -> bool:
        return t - self.changed_at.get(vid, -np.inf) <= self.cut_in_window_s + 1e-9

    def judge(self, ev: CollisionEvent, controlled: set[str]) -> dict[str, Any]:
        """Which controlled vehicle is at fault in ``ev`` (``at_fault`` None: none) and why."""
        col, vic, t = ev.collider, ev.victim, ev.time_s
        at_fault, rule = None, "human"
        if ev.kind in SAME_LANE_KINDS:
            # rear-end: the follower (collider) is at fault unless the leader cut in
            if vic in controlled and self._cut_in(vic, t):
                at_fault, rule = vic, "cut-in"
            elif col in controlled and not self._cut_in(vic, t):
                at_fault, rule = col, "rear-end"
            elif col in controlled:
                rule = "cut-in by victim"
        elif ev.kind == "side":
            # a lateral contact: a lane change into an occupied place
            changers = [v for v in (col, vic) if v in controlled and self._cut_in(v, t)]
            if changers:
                at_fault, rule = changers[0], "cut-in"
            elif col in controlled:
                at_fault, rule = col, "side contact"
        elif "ped" in ev.victim_type.lower() or "ped" in ev.collider_type.lower():
            # a controlled vehicle that moved into a person on a crossing; one standing still
            # that a person walked into did not enter the zone (reported apart)
            av = col if col in controlled else vic if vic in controlled else None
            if av is not None and self.speed.get(av, 0.0) > STANDING_MPS:
                at_fault, rule = av, "pedestrian"
            elif av is not None:
                rule = "pedestrian walked into a standing vehicle"
        else:
            for av, foe in ((col, vic), (vic, col)):
                if av not in controlled:
                    continue
                told = self._told(av, foe, t)
                other = self._told(foe, av, t) if foe in controlled else None
                if told is None and other is None:
                    at_fault, rule = av, "conflict unknown to the bridge"
                elif told or (told is None and other is False):
                    at_fault, rule = av, "entered without priority"
                if at_fault is not None:
                    break
            else:
                rule = "foe without priority"
        verdict = {
            "time_s": t,
            "collider": col,
            "victim": vic,
            "kind": ev.kind,
            "lane": ev.lane,
            "at_fault": at_fault,
            "rule": rule,
        }
        self.verdicts.append(verdict)
        return verdict


def shield_config_for(
    world: World,
    standstill_gap_m: float = MAX_MIN_GAP_M,
    *,
    accel_min_mps2: float = -6.0,
    accel_max_mps2: float = 3.0,
) -> ShieldConfig:
    """The shield for a world: the actuation interval (default -6..3 m/s², the env's), the
    network's top speed limit, humans braking down to SUMO's emergency deceleration of
    9 m/s², and a standstill gap of at least every vType's minGap (SUMO registers a collision
    when a gap falls below the follower's minGap)."""
    top = max(world.net.lane_speed_mps.values())
    risk = RiskSchedule(standstill_gap_m=(standstill_gap_m, max(standstill_gap_m, 5.0)))
    return ShieldConfig(
        dt_s=world.dt,
        accel_min_mps2=accel_min_mps2,
        accel_max_mps2=accel_max_mps2,
        speed_max_mps=top,
        leader_brake_mps2=9.0,
        risk=risk,
    )


def run_closed_loop(
    scenario: str,
    rng: np.random.Generator,
    *,
    shielded: bool = True,
    duration_s: float = 90.0,
    demand: str = "medium",
    av_share: float = 0.3,
    conflicts: bool = True,
    risk: float | None = None,
    lane_change_rate: float = 0.05,
    collision_action: str = "remove",
) -> dict[str, Any]:
    """Run one scenario for ``duration_s`` simulated seconds; return the counts.

    ``risk``: a constant risk for every vehicle, or ``None`` for ``proxy_risk``. Returns
    collisions (all, involving a controlled vehicle, controlled at fault by our rules and by
    SUMO's collider flag), the verdicts, interventions (vehicle steps whose acceleration the
    shield changed, lane changes refused), controlled vehicle steps and throughput.
    """
    cfg: ShieldConfig | None = None
    with World(
        scenario,
        rng,
        demand=demand,
        av_share=av_share,
        duration_s=duration_s + 60.0,
        collision_action=collision_action,
        junction_lookahead_m=80.0,
    ) as world:
        cfg = shield_config_for(world)
        shield = Shield(cfg) if shielded else None
        adapter = SceneAdapter(world.spec.net_file, conflicts=conflicts)
        judge = FaultJudge(cut_in_window_s=cfg.lane_change_duration_s)
        sc = world.start()
        steps = accel_changed = lc_proposed = lc_refused = fallbacks = 0
        seen = 0
        while world.time_s < duration_s - 1e-9:
            accel, lc = aggressive_proposal(rng, sc, cfg, lane_change_rate=lane_change_rate)
            scene = adapter(sc)
            lc = np.where(road_allows(scene.lateral.allowed, lc), lc, 0)
            lc_proposed += int(np.count_nonzero(lc))
            if shield is not None:
                r = proxy_risk(scene) if risk is None else np.full(sc.n, risk)
                out = shield.filter(scene, accel_mps2=accel, risk=r, lane_change=lc)
                accel_changed += int(np.count_nonzero(out.intervened))
                fallbacks += int(np.count_nonzero(out.fallback))
                lc_refused += int(np.count_nonzero(lc != out.lane_change))
                accel, lc = out.accel_mps2, out.lane_change
            else:
                accel = np.clip(accel, cfg.accel_min_mps2, cfg.accel_max_mps2)
            steps += int(np.count_nonzero(sc.controlled))
            judge.observe(sc)
            sc = world.step(accel, lc)
            events = world.collisions.events
            for ev in events[seen:]:
                judge.judge(ev, controlled_ids(ev))
            seen = len(events)
        counts = world.collisions.counts()
        throughput = float(sum(world.throughput_vph().values()))
    at_fault = [v for v in judge.verdicts if v["at_fault"] is not None]
    return {
        "scenario": scenario,
        "shielded": shielded,
        "duration_s": duration_s,
        "collisions": counts["total"],
        "controlled_involved": counts["controlled_involved"],
        "sumo_collider_controlled": counts["controlled_at_fault"],
        "at_fault": len(at_fault),
        "at_fault_events": at_fault,
        "verdicts": judge.verdicts,
        "controlled_steps": steps,
        "accel_interventions": accel_changed,
        "lane_changes_proposed": lc_proposed,
        "lane_changes_refused": lc_refused,
        "fallbacks": fallbacks,
        "throughput_vph": throughput,
    }


def road_allows(allowed: NDArray[np.bool_], lc: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Proposals towards a lane that exists (as the env ignores the others)."""
    return np.where(lc > 0, allowed[:, 1], np.where(lc < 0, allowed[:, 0], True))


def controlled_ids(ev: CollisionEvent) -> set[str]:
    """Ids of the event's vehicles whose vType is the controlled one."""
    return {
        v
        for v, t in ((ev.collider, ev.collider_type), (ev.victim, ev.victim_type))
        if is_av_type(t)
    }

"""How many junction collisions SUMO misses without ``--collision.check-junctions``.

For the intersection and the roundabout, over a few seeds: the same world (same demand, same
SUMO seed) is run twice, once with ``--collision.check-junctions true`` and once with
``false``, with unshielded, aggressive controlled vehicles (``aggressive_proposal``: 70 % full
throttle, else a uniform acceleration in [-6, 3] m/s², random lane changes towards existing
lanes, all drawn from one seeded generator per run). The collision action is ``warn``, so
detection changes nothing in the dynamics: both runs follow the same trajectories (checked by
a digest of every vehicle's position at every step), and the two sets of reported collisions
(a pair in contact over consecutive steps counts once, ``CollisionLog``) can be compared event
by event. A *junction collision* is one reported on an internal (``:``) lane or of SUMO type
``junction`` (pedestrians on crossings included). It is *unreported* without the check when
the run without it never reports that pair of vehicles (either order) at all, *late* when it
reports the pair only later (once they are on a normal lane), *reported* when at the same
step. The share unreported is unreported / junction collisions found with the check.

Writes ``benchmarks/results/junction_collisions.json`` atomically.

Usage: python benchmarks/junction_collisions.py [--seeds 0 1 2] [--duration-s 120] [--out FILE]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.shielded_sumo.adapter import SceneAdapter
from rarl_safe.shielded_sumo.closed_loop import aggressive_proposal, road_allows, shield_config_for
from scenarios.sumo import World
from scenarios.sumo.events import CollisionEvent

SCENARIOS = ("intersection-v0", "roundabout-v0")


def _is_junction(ev: CollisionEvent) -> bool:
    return ev.lane.startswith(":") or ev.kind == "junction"


def run(scenario: str, seed: int, *, check_junctions: bool, duration_s: float,
        demand: str, av_share: float) -> dict[str, Any]:
    """One unshielded run; returns its collision events and a digest of the trajectories."""
    rng = np.random.default_rng(seed)
    digest = hashlib.sha256()
    with World(scenario, rng, demand=demand, av_share=av_share, duration_s=duration_s + 60.0,
               collision_action="warn", check_junctions=check_junctions) as world:
        cfg = shield_config_for(world)
        adapter = SceneAdapter(world.spec.net_file)
        sc = world.start()
        while world.time_s < duration_s - 1e-9:
            accel, lc = aggressive_proposal(rng, sc, cfg)
            lc = np.where(road_allows(adapter.allowed(sc), lc), lc, 0)
            accel = np.clip(accel, cfg.accel_min_mps2, cfg.accel_max_mps2)
            sc = world.step(accel, lc)
            digest.update("|".join(sc.ids).encode())
            digest.update(np.round(sc.xy_m, 6).tobytes())
        events = list(world.collisions.events)
    return {"events": events, "digest": digest.hexdigest()}


def _pair(ev: CollisionEvent) -> frozenset[str]:
    return frozenset((ev.collider, ev.victim))


def measure(scenario: str, seed: int, duration_s: float, demand: str,
            av_share: float) -> dict[str, Any]:
    on = run(scenario, seed, check_junctions=True, duration_s=duration_s, demand=demand,
             av_share=av_share)
    off = run(scenario, seed, check_junctions=False, duration_s=duration_s, demand=demand,
              av_share=av_share)
    junction_on = [e for e in on["events"] if _is_junction(e)]
    first_off: dict[frozenset[str], float] = {}
    for e in off["events"]:
        first_off.setdefault(_pair(e), e.time_s)
    missed = [e for e in junction_on if _pair(e) not in first_off]
    late = [e for e in junction_on
            if _pair(e) in first_off and first_off[_pair(e)] > e.time_s + 1e-6]
    return {
        "scenario": scenario,
        "seed": seed,
        "same_trajectories": on["digest"] == off["digest"],
        "collisions_with_check": len(on["events"]),
        "collisions_without_check": len(off["events"]),
        "junction_collisions_with_check": len(junction_on),
        "junction_collisions_without_check": sum(_is_junction(e) for e in off["events"]),
        "junction_collisions_unreported": len(missed),
        "junction_collisions_reported_late": len(late),
        "unreported_kinds": sorted({e.kind for e in missed}),
        "junction_collisions_with_controlled": sum(
            e.controlled_involved for e in on["events"] if _is_junction(e)),
        "share_unreported": len(missed) / len(junction_on) if junction_on else None,
        "kinds_with_check": sorted({e.kind for e in on["events"]}),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--duration-s", type=float, default=120.0)
    parser.add_argument("--demand", default="medium")
    parser.add_argument("--av-share", type=float, default=0.3)
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).parent / "results" / "junction_collisions.json")
    args = parser.parse_args()
    rows = []
    for scenario in SCENARIOS:
        for seed in args.seeds:
            row = measure(scenario, seed, args.duration_s, args.demand, args.av_share)
            rows.append(row)
            print(f"{scenario} seed {seed}: {row['junction_collisions_with_check']} junction "
                  f"collisions with the check, {row['junction_collisions_unreported']} unreported "
                  f"and {row['junction_collisions_reported_late']} late without it (same "
                  f"trajectories: {row['same_trajectories']})")
    summary = {}
    for scenario in SCENARIOS:
        mine = [r for r in rows if r["scenario"] == scenario]
        found = sum(r["junction_collisions_with_check"] for r in mine)
        missed = sum(r["junction_collisions_unreported"] for r in mine)
        late = sum(r["junction_collisions_reported_late"] for r in mine)
        shares = [r["share_unreported"] for r in mine if r["share_unreported"] is not None]
        summary[scenario] = {
            "junction_collisions_with_check": found,
            "junction_collisions_unreported": missed,
            "junction_collisions_reported_late": late,
            "all_collisions_with_check": sum(r["collisions_with_check"] for r in mine),
            "share_unreported": missed / found if found else None,
            "share_unreported_or_late": (missed + late) / found if found else None,
            "share_unreported_min_over_seeds": min(shares) if shares else None,
            "share_unreported_max_over_seeds": max(shares) if shares else None,
            "all_trajectories_identical": all(r["same_trajectories"] for r in mine),
        }
        print(f"{scenario}: {missed}/{found} junction collisions unreported without the check")
    result = {
        "description": __doc__,
        "settings": {"seeds": args.seeds, "duration_s": args.duration_s, "demand": args.demand,
                     "av_share": args.av_share, "collision_action": "warn",
                     "controls": "aggressive_proposal, unshielded"},
        "platform": platform.platform(),
        "summary": summary,
        "runs": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=args.out.parent, suffix=".json.tmp")
    with os.fdopen(fd, "w") as fh:
        json.dump(result, fh, indent=2)
        fh.write("\n")
    os.chmod(tmp, 0o644)  # mkstemp creates it private
    os.replace(tmp, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

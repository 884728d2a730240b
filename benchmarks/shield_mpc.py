"""Predictive (MPC) shield against the one-step shield: latency and closed-loop behaviour.

Scenes are platoons of ``rarl_safe.shielded_sumo.platoon``: a human leader braking at random at
``B_L`` and careless followers (IDM free-road term, they ignore the gap). P platoons of 10
vehicles side by side make one scene of N = 10 P vehicles (10 and 100 here). Both shields
see the same scenes, seeds and proposals; one seeded generator drives every leader.

Closed-loop metrics (per shield, averaged over seeds): mean intervention |a - proposal| of
the followers, mean follower speed, distance covered by the last follower, throughput as the
flow q = 3600 v / spacing [veh/h] at the followers' mean speed and mean spacing, minimum gap.
"mpc" is the default predictive shield (``invariant_horizon``: h_k >= 0 over the horizon, first
action gated on h(x_1) >= 0); "mpc_decay" the old formulation (per-step decay, first action on
the one-step rows).

Usage: python benchmarks/shield_mpc.py [--steps 600] [--seeds 3] [--latency-steps 30]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.shield.mpc import MPCConfig, PredictiveShield
from rarl_safe.shielded_sumo.platoon import PlatoonConfig, PlatoonWorld, proxy_risk

CFG = ShieldConfig()


class Platoons:
    """P independent platoons of one leader and 9 followers, as one scene."""

    def __init__(self, count: int, seed: int, initial_gap_m: float, brake_p: float) -> None:
        self.rng = np.random.default_rng(seed)
        config = PlatoonConfig(followers=9, initial_gap_m=initial_gap_m, brake_probability=brake_p)
        self.worlds = [
            PlatoonWorld(config, self.rng, CFG.leader_brake, CFG.accel_max_mps2)
            for _ in range(count)
        ]
        self.travelled_m = 0.0

    def scene(self) -> Scene:
        scenes = [w.scene() for w in self.worlds]
        offset = 10 * np.arange(len(scenes))
        return Scene(
            np.concatenate([s.speed_mps for s in scenes]),
            np.concatenate([s.controlled for s in scenes]),
            np.concatenate([s.pairs + o for s, o in zip(scenes, offset, strict=True)]),
            np.concatenate([s.gap_m for s in scenes]),
        )

    def proposal(self) -> np.ndarray:
        return np.concatenate([w.careless_proposal() for w in self.worlds])

    def step(self, accel: np.ndarray) -> None:
        for i, world in enumerate(self.worlds):
            a = accel[10 * i : 10 * i + 10].copy()
            a[0] = world.leader_accel()
            last = world.position_m[-1]
            world.step(a, CFG.dt_s)
            self.travelled_m += float(world.position_m[-1] - last) / len(self.worlds)


def run(
    shield: Shield | PredictiveShield, platoons: int, seed: int, steps: int, gap: float = 20.0
) -> dict[str, Any]:
    """Closed loop; per-step filter times and the metrics of the module docstring."""
    world = Platoons(platoons, seed, gap, brake_p=0.03)
    times: list[float] = []
    change: list[float] = []
    speed: list[float] = []
    flow: list[float] = []
    min_gap, statuses = np.inf, dict[str, int]()
    for _ in range(steps):
        scene = world.scene()
        proposal = world.proposal()
        t0 = time.perf_counter()
        out = shield.filter(scene, accel_mps2=proposal, risk=proxy_risk(scene))
        times.append(time.perf_counter() - t0)
        statuses[out.status] = statuses.get(out.status, 0) + 1
        ctrl = scene.controlled
        change.append(float(np.abs(out.accel_mps2 - out.proposal_mps2)[ctrl].mean()))
        world.step(out.accel_mps2)
        gaps = np.concatenate([w.gaps_m() for w in world.worlds])
        min_gap = min(min_gap, float(gaps.min()))
        v = float(np.concatenate([w.speed_mps[1:] for w in world.worlds]).mean())
        speed.append(v)
        flow.append(3600.0 * v / (float(gaps.mean()) + world.worlds[0].config.vehicle_length_m))
    return {
        "median_ms": 1e3 * statistics.median(times[1:]),
        "p95_ms": 1e3 * float(np.percentile(times[1:], 95)),
        "first_call_ms": 1e3 * times[0],
        "mean_intervention_mps2": float(np.mean(change)),
        "mean_speed_mps": float(np.mean(speed)),
        "last_follower_distance_m": world.travelled_m,
        "flow_veh_per_h": float(np.mean(flow)),
        "min_gap_m": min_gap,
        "collisions": int(min_gap <= 0.0),
        "status": statuses,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--latency-steps", type=int, default=30)
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "results" / "shield_mpc.json"
    )
    args = parser.parse_args()
    mpc_cfg = MPCConfig()
    result: dict[str, Any] = {
        "config": {
            "dt_s": CFG.dt_s,
            "horizon_steps": mpc_cfg.horizon_steps,
            "plan_dt_s": mpc_cfg.plan_dt_s,
            "horizon_s": CFG.dt_s + mpc_cfg.plan_dt_s * (mpc_cfg.horizon_steps - 1),
            "later_weight": mpc_cfg.later_weight,
            "invariant_horizon": mpc_cfg.invariant_horizon,
            "cpus": os.cpu_count(),
        },
        "latency": {},
        "closed_loop": {},
    }
    for n in (10, 100):
        row = {}
        for name, shield in (("one_step", Shield(CFG)), ("mpc", PredictiveShield(CFG, mpc_cfg))):
            stats = run(shield, n // 10, seed=0, steps=args.latency_steps)
            row[name] = {k: stats[k] for k in ("median_ms", "p95_ms", "first_call_ms")}
        row["ratio_median"] = row["mpc"]["median_ms"] / row["one_step"]["median_ms"]
        result["latency"][f"N={n}"] = row
        print(
            f"N={n:4d}  one-step {row['one_step']['median_ms']:8.3f} ms  mpc "
            f"{row['mpc']['median_ms']:8.1f} ms (p95 {row['mpc']['p95_ms']:.1f})  "
            f"ratio {row['ratio_median']:.0f}x"
        )
    keys = (
        "mean_intervention_mps2",
        "mean_speed_mps",
        "last_follower_distance_m",
        "flow_veh_per_h",
        "min_gap_m",
    )
    makers: tuple[tuple[str, Any], ...] = (
        ("one_step", lambda: Shield(CFG)),
        ("mpc", lambda: PredictiveShield(CFG, mpc_cfg)),
        ("mpc_decay", lambda: PredictiveShield(CFG, MPCConfig(invariant_horizon=False))),
    )
    for name, make in makers:
        runs = [
            run(make(), 1, seed, args.steps, gap=15.0 + 5.0 * seed) for seed in range(args.seeds)
        ]
        summary: dict[str, Any] = {k: float(np.mean([r[k] for r in runs])) for k in keys}
        summary["min_gap_m"] = float(min(r["min_gap_m"] for r in runs))
        summary["collisions"] = sum(r["collisions"] for r in runs)
        summary["per_seed"] = [{k: r[k] for k in (*keys, "status")} for r in runs]
        result["closed_loop"][name] = summary
        print(
            f"{name:8s}  intervention {summary['mean_intervention_mps2']:.4f} m/s^2  speed "
            f"{summary['mean_speed_mps']:.3f} m/s  last follower "
            f"{summary['last_follower_distance_m']:.1f} m  flow {summary['flow_veh_per_h']:.0f} "
            f"veh/h  min gap {summary['min_gap_m']:.2f} m  collisions {summary['collisions']}"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=args.out.parent, delete=False, suffix=".tmp") as fh:
        json.dump(result, fh, indent=2)
    os.replace(fh.name, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

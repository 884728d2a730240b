"""Closed loop in SUMO: shielded vs unshielded aggressive proposals, per scenario family.

Writes benchmarks/results/shield_sumo_closed_loop.json (atomically) and prints the table
of docs/shield_sumo.md. Usage: python benchmarks/shield_sumo_closed_loop.py [--duration-s 120]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from rarl_safe.shielded_sumo.closed_loop import run_closed_loop

SCENARIOS = ("highway-merge-v0", "intersection-v0", "roundabout-v0")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration-s", type=float, default=120.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).parent / "results" / "shield_sumo_closed_loop.json",
    )
    args = parser.parse_args()
    rows = []
    print("| scenario | shield | at fault | collisions | with AV | AV collider | AV steps | "
          "interventions | lane changes refused | throughput (veh/h) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for scenario in SCENARIOS:
        for shielded in (True, False):
            res = run_closed_loop(scenario, np.random.default_rng(args.seed), shielded=shielded,
                                  duration_s=args.duration_s)
            res.pop("verdicts")
            rows.append(res)
            share = res["accel_interventions"] / max(res["controlled_steps"], 1)
            print(f"| `{scenario}` | {'yes' if shielded else 'no'} | {res['at_fault']} | "
                  f"{res['collisions']} | {res['controlled_involved']} | "
                  f"{res['sumo_collider_controlled']} | {res['controlled_steps']} | "
                  f"{100 * share:.0f} % | {res['lane_changes_refused']}/"
                  f"{res['lane_changes_proposed']} | {res['throughput_vph']:.0f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=args.out.parent, delete=False, suffix=".tmp") as fh:
        json.dump({"duration_s": args.duration_s, "seed": args.seed, "runs": rows}, fh,
                  indent=2, default=str)
    os.replace(fh.name, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

"""Built-in controllers behind the shield: every scenario family, every demand, with and
without the shield (same seeds), through the runner of ``rarl-safe shield``.

Target (issue 7): shielded, zero collisions with a controlled vehicle at fault everywhere; the
throughput within 10 % of the unshielded run wherever that run had no at-fault collision.
Writes benchmarks/results/shield_controllers.json (atomically) and prints a table.
Usage: python benchmarks/shield_controllers.py [--steps 1200] [--seeds 0] [--controllers ...]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from rarl_safe.controllers import BUILTIN
from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield
from rarl_safe.shielded_sumo.run.report import clean, public, write_atomic
from scenarios import DEMAND_LEVELS, list_scenarios

THROUGHPUT_TOLERANCE = 0.10


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1200)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--controllers", nargs="+", default=list(BUILTIN))
    parser.add_argument("--scenarios", nargs="+", default=list_scenarios())
    parser.add_argument("--demands", nargs="+", default=list(DEMAND_LEVELS))
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).parent / "results" / "shield_controllers.json")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    print("| scenario | demand | controller | seed | at fault (shield / none) | collisions "
          "(shield / none) | throughput veh/h (shield / none) | ratio | interventions | "
          "fallback | target |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for scenario in args.scenarios:
        for demand in args.demands:
            for controller in args.controllers:
                for seed in args.seeds:
                    res = {}
                    for shielded in (True, False):
                        cfg = ShieldRunConfig(scenario=scenario, controller=controller,
                                              demand=demand, steps=args.steps, seed=seed,
                                              shielded=shielded)
                        got = run_shield(cfg)
                        res[shielded] = {**public(got), "at_fault_events": got["at_fault_events"]}
                    sh, un = res[True], res[False]
                    ratio = (sh["throughput_veh_per_h"] / un["throughput_veh_per_h"]
                             if un["throughput_veh_per_h"] > 0 else None)
                    safe = sh["collisions_at_fault"] == 0
                    tp_applies = un["collisions_at_fault"] == 0
                    tp_ok = (not tp_applies or (ratio is not None
                                                and ratio >= 1.0 - THROUGHPUT_TOLERANCE))
                    row = {"scenario": scenario, "demand": demand, "controller": controller,
                           "seed": seed, "steps": args.steps, "shielded": sh, "unshielded": un,
                           "throughput_ratio": ratio, "zero_at_fault": safe,
                           "throughput_target_applies": tp_applies,
                           "throughput_within_10pct": tp_ok if tp_applies else None}
                    rows.append(row)
                    verdict = ("ok" if safe and tp_ok else
                               "AT FAULT" if not safe else "throughput")
                    print(f"| `{scenario}` | {demand} | {controller} | {seed} | "
                          f"{sh['collisions_at_fault']} / {un['collisions_at_fault']} | "
                          f"{sh['collisions_total']} / {un['collisions_total']} | "
                          f"{sh['throughput_veh_per_h']:.0f} / {un['throughput_veh_per_h']:.0f} | "
                          f"{'-' if ratio is None else f'{ratio:.2f}'} | "
                          f"{100 * sh['intervention_rate']:.0f} % | {sh['fallback_steps']} | "
                          f"{verdict} |", flush=True)
    doc = {
        "steps": args.steps, "seeds": args.seeds, "step_s": 0.1,
        "throughput_tolerance": THROUGHPUT_TOLERANCE,
        "runs": rows,
        "all_zero_at_fault": all(r["zero_at_fault"] for r in rows),
        "shielded_at_fault_total": sum(r["shielded"]["collisions_at_fault"] for r in rows),
        "unshielded_at_fault_total": sum(r["unshielded"]["collisions_at_fault"] for r in rows),
        "throughput_target": {
            "applies": sum(bool(r["throughput_target_applies"]) for r in rows),
            "met": sum(r["throughput_within_10pct"] is True for r in rows),
        },
        "wall_s": time.perf_counter() - start,
    }
    write_atomic(args.out, json.dumps(clean(doc), indent=2, default=str) + "\n")
    print(f"shielded at fault: {doc['shielded_at_fault_total']} (unshielded "
          f"{doc['unshielded_at_fault_total']}); throughput target met "
          f"{doc['throughput_target']['met']}/{doc['throughput_target']['applies']}; "
          f"wrote {args.out}")
    return doc


if __name__ == "__main__":
    main()

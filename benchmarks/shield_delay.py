"""Delays and noise (issue 22): every family x demand x built-in controller through the runner
of ``rarl-safe shield`` under four sensing conditions, same seed:

- ``exact``: the plain shield on exact, current readings (the baseline);
- ``bounds``: readings delayed and perturbed at the shield's default sensing bounds
  (``SensingBounds()``), through the delay compensator; the guarantee covers this case;
- ``beyond``: the true delays and errors ``--beyond`` times the bounds (the compensator still
  assumes the bounds);
- ``ignored``: readings at the bounds, the shield taking them as exact
  (``SensingBounds(compensate=False)``).

Reports at-fault collisions, all collisions and throughput per run, the throughput cost of the
margins (``bounds`` over ``exact``), and writes benchmarks/results/shield_delay.json atomically
after every run; an interrupted run resumes from it (``--resume``). Usage:
``python benchmarks/shield_delay.py [--steps 1200] [--scenarios ...] [--demands ...]
[--controllers ...] [--conditions ...] [--resume]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from rarl_safe.controllers import BUILTIN
from rarl_safe.shield.config import SensingBounds
from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield
from rarl_safe.shielded_sumo.run.report import clean, public, write_atomic
from rarl_safe.shielded_sumo.sensing import SensingNoise
from scenarios import DEMAND_LEVELS, list_scenarios

CONDITIONS = ("exact", "bounds", "beyond", "ignored")
KEEP = ("collisions_total", "collisions_controlled_involved", "collisions_at_fault",
        "throughput_veh_per_h", "mean_speed_mps", "intervention_rate", "fallback_steps",
        "lane_changes_refused", "lane_changes_proposed", "simulated_s", "wall_s")


def noise_for(condition: str, beyond: float) -> tuple[SensingNoise, SensingBounds | None]:
    """The true delays/errors and the shield's bounds of a condition."""
    b = SensingBounds()
    at = SensingNoise(b.max_delay_s, b.human_max_delay_s, b.gap_error_m, b.speed_error_mps)
    if condition == "exact":
        return SensingNoise(), None
    if condition == "bounds":
        return at, None
    if condition == "beyond":
        return SensingNoise(b.max_delay_s * beyond, b.human_max_delay_s * beyond,
                            b.gap_error_m * beyond, b.speed_error_mps * beyond), None
    if condition == "ignored":
        return at, SensingBounds(compensate=False)
    raise ValueError(f"unknown condition {condition!r}; choose from {CONDITIONS}")


def _key(row: dict[str, Any]) -> tuple[str, str, str, str]:
    return row["scenario"], row["demand"], row["controller"], row["condition"]


def table(rows: list[dict[str, Any]]) -> str:
    """Markdown: one line per (scenario, demand, controller) with every condition run."""
    by = {_key(r): r for r in rows}
    combos = sorted({k[:3] for k in by})
    lines = ["| scenario | demand | controller | at fault: exact / bounds / beyond / ignored | "
             "collisions: exact / bounds / beyond / ignored | throughput exact [veh/h] | "
             "bounds / exact |", "|---|---|---|---|---|---|---|"]
    for combo in combos:
        got = [by.get((*combo, c)) for c in CONDITIONS]
        fault = " / ".join("-" if r is None else str(r["collisions_at_fault"]) for r in got)
        coll = " / ".join("-" if r is None else str(r["collisions_total"]) for r in got)
        ex, bd = got[0], got[1]
        tp = "-" if ex is None else f"{ex['throughput_veh_per_h']:.0f}"
        ratio = ("-" if ex is None or bd is None or not ex["throughput_veh_per_h"]
                 else f"{bd['throughput_veh_per_h'] / ex['throughput_veh_per_h']:.3f}")
        lines.append(f"| {' | '.join(combo)} | {fault} | {coll} | {tp} | {ratio} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--beyond", type=float, default=4.0,
                        help="true delays and errors of the 'beyond' condition / the bounds")
    parser.add_argument("--scenarios", nargs="+", default=list_scenarios())
    parser.add_argument("--demands", nargs="+", default=list(DEMAND_LEVELS))
    parser.add_argument("--controllers", nargs="+", default=list(BUILTIN))
    parser.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=CONDITIONS)
    parser.add_argument("--resume", action="store_true", help="keep the runs already in --out")
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).parent / "results" / "shield_delay.json")
    args = parser.parse_args(argv)
    rows: list[dict[str, Any]] = []
    if args.resume and args.out.exists():
        rows = json.loads(args.out.read_text())["runs"]
    done = {_key(r) for r in rows}
    start = time.perf_counter()

    def doc() -> dict[str, Any]:
        return clean({"steps": args.steps, "seed": args.seed, "beyond": args.beyond,
                      "step_s": 0.1, "bounds": vars(SensingBounds()), "conditions": CONDITIONS,
                      "runs": rows,
                      "at_fault_at_bounds": sum(r["collisions_at_fault"] for r in rows
                                                if r["condition"] == "bounds")})

    for scenario in args.scenarios:
        for demand in args.demands:
            for controller in args.controllers:
                for condition in args.conditions:
                    key = (scenario, demand, controller, condition)
                    if key in done:
                        continue
                    noise, bounds = noise_for(condition, args.beyond)
                    cfg = ShieldRunConfig(scenario=scenario, controller=controller,
                                          demand=demand, steps=args.steps, seed=args.seed,
                                          sensing=noise, shield_sensing=bounds)
                    got = run_shield(cfg)
                    kept = {k: public(got)[k] for k in KEEP}
                    rows.append({"scenario": scenario, "demand": demand,
                                 "controller": controller, "condition": condition, **kept,
                                 "at_fault_events": got["at_fault_events"]})
                    write_atomic(args.out, json.dumps(doc(), indent=1) + "\n")
                    print(f"{scenario} {demand} {controller} {condition}: at fault "
                          f"{kept['collisions_at_fault']}, collisions "
                          f"{kept['collisions_total']}, throughput "
                          f"{kept['throughput_veh_per_h']:.0f} veh/h", flush=True)
    out = doc()
    out["wall_s"] = time.perf_counter() - start
    write_atomic(args.out, json.dumps(out, indent=1) + "\n")
    print(table(rows))
    return out


if __name__ == "__main__":
    main()

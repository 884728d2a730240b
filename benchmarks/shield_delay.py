"""Delays and noise (issue 22): every family x demand x built-in controller through the runner
of ``rarl-safe shield`` under four sensing conditions, same seed:

- ``exact``: the plain shield on exact, current readings (the baseline);
- ``bounds``: readings delayed and perturbed at the shield's default sensing bounds
  (``SensingBounds()``), through the delay compensator; the guarantee covers this case;
- ``beyond`` and ``far``: the true delays and errors ``--beyond`` (default 4) and ``--far``
  (default 16) times the bounds (the compensator still assumes the bounds);
- ``ignored`` and ``ignored_far``: readings at the bounds and at ``--far`` times them, the
  shield taking them as exact (``SensingBounds(compensate=False)``).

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

import numpy as np

from rarl_safe.controllers import BUILTIN
from rarl_safe.shield import Scene, ShieldConfig
from rarl_safe.shield.barrier import barrier_m, required_gap_m
from rarl_safe.shield.config import SensingBounds
from rarl_safe.shield.delay import DelayCompensator, SensedScene
from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield
from rarl_safe.shielded_sumo.run.report import clean, public, write_atomic
from rarl_safe.shielded_sumo.sensing import SensingNoise
from rarl_safe.verify.adversarial_delay import delayed_lane
from scenarios import DEMAND_LEVELS, list_scenarios

CONDITIONS = ("exact", "bounds", "beyond", "far", "ignored", "ignored_far")
KEEP = ("collisions_total", "collisions_controlled_involved", "collisions_at_fault",
        "throughput_veh_per_h", "mean_speed_mps", "intervention_rate", "fallback_steps",
        "lane_changes_refused", "lane_changes_proposed", "simulated_s", "wall_s")


def scaled(factor: float) -> SensingNoise:
    """True delays and errors ``factor`` times the default sensing bounds."""
    b = SensingBounds()
    return SensingNoise(b.max_delay_s * factor, b.human_max_delay_s * factor,
                        b.gap_error_m * factor, b.speed_error_mps * factor)


def noise_for(condition: str, beyond: float, far: float
              ) -> tuple[SensingNoise, SensingBounds | None]:
    """The true delays/errors and the shield's bounds (None: the default) of a condition."""
    naive = SensingBounds(compensate=False)
    table_ = {"exact": (SensingNoise(), None), "bounds": (scaled(1.0), None),
              "beyond": (scaled(beyond), None), "far": (scaled(far), None),
              "ignored": (scaled(1.0), naive), "ignored_far": (scaled(far), naive)}
    if condition not in table_:
        raise ValueError(f"unknown condition {condition!r}; choose from {CONDITIONS}")
    return table_[condition]


def margin_cost(speeds: tuple[float, ...] = (5.0, 15.0, 30.0)) -> list[dict[str, Any]]:
    """The extra gap the compensator needs at the default bounds, by bisection on the real
    gap: follower and human leader at the same constant speed, every reading at its bound's
    age and off by its error in the worst direction (gap and leader speed low, own speed
    high). Computed with the compensator itself."""
    cfg = ShieldConfig()
    b = cfg.sensing
    k_c, k_h = b.delay_steps(cfg.dt_s, False), b.delay_steps(cfg.dt_s, True)
    ids = ("ego", "leader")
    rows = []
    for speed in speeds:
        for risk in (0.0, 1.0):
            def virtual_barrier(gap: float, v: float = speed, r: float = risk) -> float:
                comp = DelayCompensator(cfg)
                own, lead, read = v + b.speed_error_mps, v - b.speed_error_mps, gap - b.gap_error_m

                def sensed(age_c: int, age_h: int) -> SensedScene:
                    scene = Scene([own, lead], [True, False], [[0, 1]], [read], ids)
                    return SensedScene(scene, np.array([age_c, age_h]), np.array([age_h]),
                                       np.array([lead]))

                for _ in range(max(k_c, k_h)):  # steady state: the history holds a = 0
                    comp.virtual_scene(sensed(0, 0))
                    comp.record(ids, np.array([True, False]), np.zeros(2))
                out = comp.virtual_scene(sensed(k_c, k_h)).scene
                return float(barrier_m(out.gap_m[0], out.speed_mps[0], out.speed_mps[2], r,
                                       cfg)) if out.gap_m[0] > 0.0 else -1.0

            exact = float(required_gap_m(speed, speed, risk, cfg))
            lo, hi = exact, exact + 100.0
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if virtual_barrier(mid) >= 0.0 else (mid, hi)
            rows.append({"speed_mps": speed, "risk": risk, "exact_gap_m": exact,
                         "compensated_gap_m": hi, "extra_m": hi - exact})
    return rows


def _key(row: dict[str, Any]) -> tuple[str, str, str, str]:
    return row["scenario"], row["demand"], row["controller"], row["condition"]


def table(rows: list[dict[str, Any]]) -> str:
    """Markdown: one line per (scenario, demand, controller) with every condition run."""
    by = {_key(r): r for r in rows}
    combos = sorted({k[:3] for k in by})
    names = " / ".join(CONDITIONS)
    lines = [f"| scenario | demand | controller | at fault: {names} | collisions: {names} | "
             "throughput exact [veh/h] | bounds / exact |", "|---|---|---|---|---|---|---|"]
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


def lane_study(seeds: int = 16, steps: int = 600) -> list[dict[str, Any]]:
    """The real barrier of a lane of 3 shielded vehicles behind an adversarial human leader
    (rarl_safe.verify.adversarial_delay) with readings at 1, 2 and 4 times the bounds, with and
    without compensation: the bounds matter where SUMO traffic rarely reaches them."""
    rows = []
    for scale in (1.0, 2.0, 4.0):
        for compensate in (True, False):
            cfg = ShieldConfig(sensing=SensingBounds(compensate=compensate))
            outs = [delayed_lane(cfg, seed, steps, scale=scale) for seed in range(seeds)]
            rows.append({"scale": scale, "compensate": compensate, "seeds": seeds,
                         "steps": steps,
                         "min_barrier_m": min(o.min_barrier_m for o in outs),
                         "seeds_with_violation": sum(o.violations > 0 for o in outs),
                         "violation_steps": sum(o.violations for o in outs),
                         "crashes": sum(o.crashes for o in outs)})
    return rows


def summary(rows: list[dict[str, Any]]) -> str:
    """Markdown: per condition, runs and collisions; the median throughput ratio."""
    lines = ["| condition | runs | at-fault collisions | all collisions | runs with an at-fault "
             "collision |", "|---|---|---|---|---|"]
    for cond in CONDITIONS:
        got = [r for r in rows if r["condition"] == cond]
        if got:
            lines.append(f"| {cond} | {len(got)} | {sum(r['collisions_at_fault'] for r in got)} "
                         f"| {sum(r['collisions_total'] for r in got)} | "
                         f"{sum(r['collisions_at_fault'] > 0 for r in got)} |")
    by = {_key(r): r for r in rows}
    ratios = sorted(r["throughput_veh_per_h"] / ex["throughput_veh_per_h"]
                    for k, r in by.items() if k[3] == "bounds"
                    for ex in [by.get((*k[:3], "exact"))]
                    if ex is not None and ex["throughput_veh_per_h"] > 0)
    if ratios:
        lines.append("")
        lines.append(f"Throughput bounds / exact over {len(ratios)} pairs: median "
                     f"{ratios[len(ratios) // 2]:.3f}, min {ratios[0]:.3f}, max {ratios[-1]:.3f}.")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--beyond", type=float, default=4.0,
                        help="true delays and errors of the 'beyond' condition / the bounds")
    parser.add_argument("--far", type=float, default=16.0,
                        help="true delays and errors of 'far' and 'ignored_far' / the bounds")
    parser.add_argument("--scenarios", nargs="+", default=list_scenarios())
    parser.add_argument("--demands", nargs="+", default=list(DEMAND_LEVELS))
    parser.add_argument("--controllers", nargs="+", default=list(BUILTIN))
    parser.add_argument("--conditions", nargs="+", default=list(CONDITIONS), choices=CONDITIONS)
    parser.add_argument("--resume", action="store_true", help="keep the runs already in --out")
    parser.add_argument("--lane", type=Path, default=None,
                        help="only run the lane study (no SUMO) and write it here")
    parser.add_argument("--table", action="store_true",
                        help="only print the summary and the table of the runs in --out")
    parser.add_argument("--margins", type=Path, default=None,
                        help="only compute the margin cost table and write it here")
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).parent / "results" / "shield_delay.json")
    args = parser.parse_args(argv)
    if args.margins is not None:
        margin_rows = margin_cost()
        margins = {"bounds": vars(SensingBounds()), "rows": margin_rows}
        write_atomic(args.margins, json.dumps(clean(margins), indent=1) + "\n")
        print("| speed [m/s] | risk | exact gap [m] | compensated gap [m] | extra [m] |")
        print("|---|---|---|---|---|")
        for r in margin_rows:
            print(f"| {r['speed_mps']:.0f} | {r['risk']:.0f} | {r['exact_gap_m']:.2f} | "
                  f"{r['compensated_gap_m']:.2f} | {r['extra_m']:.2f} |")
        return margins
    if args.lane is not None:
        lane_rows = lane_study()
        lane = {"bounds": vars(SensingBounds()), "rows": lane_rows}
        write_atomic(args.lane, json.dumps(clean(lane), indent=1) + "\n")
        print("| readings / bounds | compensated | min real barrier [m] | seeds with a "
              "violation | violating relation-steps | crashes |")
        print("|---|---|---|---|---|---|")
        for r in lane_rows:
            print(f"| {r['scale']:.0f} | {'yes' if r['compensate'] else 'no'} | "
                  f"{r['min_barrier_m']:.3f} | {r['seeds_with_violation']}/{r['seeds']} | "
                  f"{r['violation_steps']} | {r['crashes']} |")
        return lane
    if args.table:
        saved = json.loads(args.out.read_text())
        print(summary(saved["runs"]))
        print()
        print(table(saved["runs"]))
        return dict(saved)
    rows: list[dict[str, Any]] = []
    if args.resume and args.out.exists():
        rows = json.loads(args.out.read_text())["runs"]
    done = {_key(r) for r in rows}
    start = time.perf_counter()

    def doc() -> dict[str, Any]:
        return clean({"steps": args.steps, "seed": args.seed, "beyond": args.beyond,
                      "far": args.far,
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
                    noise, bounds = noise_for(condition, args.beyond, args.far)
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

"""Hour-long soak: does traffic keep moving and stay safe (issue 17, section 3)?

Cells: scenario family x demand {medium, heavy} x variant, one simulated hour (36,000 steps of
0.1 s) each, through the runner of ``rarl-safe shield``:

* ``human``: the human-only reference (``--av-share 0``: no controlled vehicle);
* ``idm``: the ``idm`` controller unshielded; ``idm+shield``, ``sumo+shield``,
  ``careless+shield``: those controllers behind the shield.

One fixed seed per cell (``--seed``, 31337) and a second one at heavy demand
(``--second-seed``). Each run's JSON is written atomically as it finishes, to
``--out-dir`` (``SCENARIO__DEMAND__VARIANT__sSEED.json``); a run whose file exists is not
run again, so the benchmark resumes. Per 5-minute window (``rarl_safe.shielded_sumo.run.
windows``): outflow (vehicles leaving the network: SUMO's arrivals), mean speed, vehicles in
the network, at-fault collisions, shield and risk latency (p50 / p99 / max), resident memory.

A run whose network has been deadlocked (``scenarios.sumo.deadlock``) for
``--stop-after-deadlock-s`` is stopped there (``stopped_at_step`` in its JSON): teleport is
off, so nothing in the cycle can move again and the rest of the hour would be a standstill;
the windows it did not run are missing, not invented, and its targets count as missed.

Targets (checked per run, printed, missed ones marked ``MISSED``; all in ``summary``):

* ``no_deadlock``: ``deadlock_s`` = 0;
* ``steady_vehicles`` / ``steady_speed``: in the last 15 minutes the vehicles in the network
  at most 1.2x, the mean speed at least 0.8x the reference run's (shielded runs: ``idm``
  unshielded of the same cell; ``idm``: the human-only run);
* ``window_throughput``: after a 5-minute warm-up, every window's outflow at least 0.8 of the
  human-only run's mean (same family, demand and seed);
* ``hour_throughput`` (shielded runs): the hour's outflow at least 0.9 of ``idm``'s;
* ``no_at_fault`` (shielded runs): 0 at-fault collisions;
* ``memory``: resident memory growth (last window minus first) under 50 MB;
* ``latency`` (shielded runs): shield latency max after the first step at most 10x the
  run's p99.

Writes the per-run files, ``--summary`` (all runs' target checks, atomically) and ``--png``
(outflow and mean speed over time, one panel per family and demand). Speed figures are wall
times on a shared machine: compare them within one run only.

Usage: nice -n 10 python benchmarks/shield_soak.py [--scenarios roundabout-v0 ...]
       [--demands heavy medium] [--variants human idm ...] [--steps 36000]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.shielded_sumo.run import ShieldRunConfig, run_shield
from rarl_safe.shielded_sumo.run.report import clean, public, write_atomic
from scenarios import list_scenarios

RESULTS = Path(__file__).parent / "results"
VARIANTS: dict[str, tuple[str, bool, bool]] = {  # name -> controller, shielded, human-only
    "human": ("idm", False, True),
    "idm": ("idm", False, False),
    "idm+shield": ("idm", True, False),
    "sumo+shield": ("sumo", True, False),
    "careless+shield": ("careless", True, False),
}
WARMUP_S = 300.0
STEADY_S = 900.0


def run_name(scenario: str, demand: str, variant: str, seed: int) -> str:
    return f"{scenario}__{demand}__{variant.replace('+', '_')}__s{seed}"


def run_one(scenario: str, demand: str, variant: str, seed: int, steps: int,
            stop_after_deadlock_s: float) -> dict[str, Any]:
    """One cell's run; the per-run document (public metrics, windows, deadlock cycles)."""
    controller, shielded, human = VARIANTS[variant]
    cfg = ShieldRunConfig(scenario=scenario, controller=controller, demand=demand, steps=steps,
                          seed=seed, shielded=shielded, av_share=0.0 if human else 0.3)

    def stop(world: Any) -> bool:
        det = world.deadlock
        return bool(det.in_deadlock and det.low_since is not None
                    and world.time_s - det.low_since >= stop_after_deadlock_s)

    got = run_shield(cfg, stop_when=stop if stop_after_deadlock_s > 0 else None)
    doc = public(got)
    doc["variant"] = variant
    doc["collisions"] = got["at_fault_events"]
    # the cycles and reason counts of each deadlock; the full edge lists stay out (size)
    doc["deadlocks"] = [{**{k: v for k, v in d.items() if k != "edges"},
                         "edge_reasons": _count(e[2] for e in d["edges"])}
                        for d in got["deadlocks"]]
    return clean(doc)


def _count(items: Any) -> dict[str, int]:
    out: dict[str, int] = {}
    for x in items:
        out[x] = out.get(x, 0) + 1
    return out


def _outflow(doc: dict[str, Any], after_s: float = 0.0) -> list[float]:
    return [w["outflow_veh_per_h"] for w in doc["windows"] if w["start_s"] >= after_s - 1e-6]


def _last(doc: dict[str, Any], key: str) -> float | None:
    end = doc["simulated_s"]
    vals = [w[key] for w in doc["windows"]
            if w["start_s"] >= end - STEADY_S - 1e-6 and w[key] is not None]
    return float(np.mean(vals)) if vals else None


def check(doc: dict[str, Any], runs: dict[str, dict[str, Any]], hour_s: float
          ) -> dict[str, bool | None]:
    """The targets of one run (module docstring); None where the reference run is missing."""
    variant = doc["variant"]
    key = (doc["config"]["scenario"], doc["config"]["demand"], doc["config"]["seed"])
    human = runs.get(run_name(*key[:2], "human", key[2]))
    idm = runs.get(run_name(*key[:2], "idm", key[2]))
    shielded = doc["config"]["shielded"]
    full = doc["stopped_at_step"] is None and doc["simulated_s"] >= hour_s - 1.0
    out: dict[str, bool | None] = {"full_hour": full, "no_deadlock": doc["deadlock_s"] == 0}
    ref = idm if shielded else human if variant == "idm" else None
    if ref is not None:
        veh, ref_veh = _last(doc, "vehicles_mean"), _last(ref, "vehicles_mean")
        spd, ref_spd = _last(doc, "mean_speed_mps"), _last(ref, "mean_speed_mps")
        out["steady_vehicles"] = (full and veh is not None and ref_veh is not None
                                  and veh <= 1.2 * ref_veh)
        out["steady_speed"] = (full and spd is not None and ref_spd is not None
                               and spd >= 0.8 * ref_spd)
    elif variant != "human":
        out["steady_vehicles"] = out["steady_speed"] = None
    if variant != "human":
        base = _outflow(human, WARMUP_S) if human is not None else []
        mine = _outflow(doc, WARMUP_S)
        out["window_throughput"] = (None if not base else
                                    full and bool(mine) and min(mine) >= 0.8 * np.mean(base))
    if shielded:
        hour = float(np.mean(_outflow(doc))) if doc["windows"] else 0.0
        ref_hour = float(np.mean(_outflow(idm))) if idm is not None and idm["windows"] else None
        out["hour_throughput"] = (None if not ref_hour else full and hour >= 0.9 * ref_hour)
        out["no_at_fault"] = doc["collisions_at_fault"] == 0
        lat = doc["shield_latency_after_first_ms"]
        out["latency"] = (None if lat["p99"] is None else lat["max"] <= 10.0 * lat["p99"])
    rss = [w["rss_mb"] for w in doc["windows"]]
    out["memory"] = bool(rss) and rss[-1] - rss[0] < 50.0
    return {k: None if v is None else bool(v) for k, v in out.items()}


def plot(runs: dict[str, dict[str, Any]], path: Path) -> None:
    """Outflow and mean speed per window over time, one column per family and demand."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = sorted({(d["config"]["scenario"], d["config"]["demand"]) for d in runs.values()})
    if not cells:
        return
    fig, axes = plt.subplots(2, len(cells), figsize=(4.2 * len(cells), 6.4), squeeze=False)
    for col, (scenario, demand) in enumerate(cells):
        for doc in sorted(runs.values(), key=lambda d: (d["variant"], d["config"]["seed"])):
            if (doc["config"]["scenario"], doc["config"]["demand"]) != (scenario, demand):
                continue
            t = [w["end_s"] / 60.0 for w in doc["windows"]]
            label = f"{doc['variant']} s{doc['config']['seed']}"
            axes[0, col].plot(t, [w["outflow_veh_per_h"] for w in doc["windows"]], marker=".",
                              label=label)
            axes[1, col].plot(t, [w["mean_speed_mps"] or 0.0 for w in doc["windows"]],
                              marker=".", label=label)
        axes[0, col].set_title(f"{scenario}, {demand}", fontsize=9)
        axes[0, col].set_ylabel("outflow [veh/h] per 5 min")
        axes[1, col].set_ylabel("mean speed, all vehicles [m/s]")
        axes[1, col].set_xlabel("simulated time [min]")
        axes[0, col].legend(fontsize=6)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=list_scenarios())
    parser.add_argument("--demands", nargs="+", default=["heavy", "medium"])
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    parser.add_argument("--steps", type=int, default=36_000)
    parser.add_argument("--seed", type=int, default=31337)
    parser.add_argument("--second-seed", type=int, default=31338,
                        help="a second seed at heavy demand (negative: none)")
    parser.add_argument("--stop-after-deadlock-s", type=float, default=600.0)
    parser.add_argument("--out-dir", type=Path, default=RESULTS / "shield_soak")
    parser.add_argument("--summary", type=Path, default=RESULTS / "shield_soak.json")
    parser.add_argument("--png", type=Path, default=RESULTS / "shield_soak.png")
    parser.add_argument("--only-existing", action="store_true",
                        help="run nothing: check, print and plot the runs already written")
    args = parser.parse_args(argv)
    hour_s = args.steps * 0.1
    todo = []
    for scenario in args.scenarios:
        for demand in args.demands:
            seeds = [args.seed] + ([args.second_seed] if demand == "heavy"
                                   and args.second_seed >= 0 else [])
            for seed in seeds:
                todo += [(scenario, demand, v, seed) for v in args.variants]
    for scenario, demand, variant, seed in ([] if args.only_existing else todo):
        path = args.out_dir / f"{run_name(scenario, demand, variant, seed)}.json"
        if path.exists():
            continue
        t0 = time.perf_counter()
        doc = run_one(scenario, demand, variant, seed, args.steps, args.stop_after_deadlock_s)
        write_atomic(path, json.dumps(doc, indent=1) + "\n")
        print(f"ran {path.name}: {doc['simulated_s']:.0f} s simulated, deadlock "
              f"{doc['deadlock_s']:.0f} s, at fault {doc['collisions_at_fault']}, "
              f"{time.perf_counter() - t0:.0f} s wall", file=sys.stderr, flush=True)
    runs = {p.stem: json.loads(p.read_text()) for p in sorted(args.out_dir.glob("*.json"))}
    rows = []
    print("| run | simulated s | deadlock s | stuck 60 s | outflow veh/h (hour) | at fault | "
          "targets |")
    print("|---|---|---|---|---|---|---|")
    for name, doc in runs.items():
        got = check(doc, runs, hour_s)
        missed = [k for k, ok in got.items() if ok is False]
        hour = float(np.mean(_outflow(doc))) if doc["windows"] else 0.0
        rows.append({"run": name, "simulated_s": doc["simulated_s"],
                     "deadlock_s": doc["deadlock_s"],
                     "vehicles_stuck_60s": doc["vehicles_stuck_60s"],
                     "outflow_veh_per_h": hour, "collisions_at_fault": doc["collisions_at_fault"],
                     "targets": got, "missed": missed})
        verdict = "ok" if not missed else "MISSED: " + ", ".join(missed)
        print(f"| {name} | {doc['simulated_s']:.0f} | {doc['deadlock_s']:.0f} | "
              f"{doc['vehicles_stuck_60s']} | {hour:.0f} | {doc['collisions_at_fault']} | "
              f"{verdict} |")
    not_run = [run_name(*c) for c in todo if run_name(*c) not in runs]
    summary = {"steps": args.steps, "runs": rows, "not_run": not_run}
    write_atomic(args.summary, json.dumps(clean(summary), indent=1) + "\n")
    plot(runs, args.png)
    if not_run:
        print(f"not run: {', '.join(not_run)}")
    return summary


if __name__ == "__main__":
    main()

"""Environment steps per second of training, every method, with and without the shield.

Medium-demand ``highway-merge-v0`` with about ``--controlled`` (10) controlled vehicles
present, on average over the timed window, in every row. The AV share that gives that load
is calibrated inside this script, separately for every method and shield setting: without
the shield the untrained policies crash and the env takes collided AVs out of the network
(a terminated agent leaves, whatever SUMO's collision action), so the unshielded runs need
a share several times larger than the shielded ones for the same number of agents. The
calibration probes are the measurement itself run untimed (it is deterministic for a given
share: seeded demand, policy and updates), searched by :func:`next_share` until the mean
number of agents is within ``--tolerance`` of the target.

Then for every method, shield off and on back to back, in one run and the same process: a
trainer (:class:`rarl_safe.learners.run.Trainer`, shipped config, one process) runs
``--warmup-s`` of simulated time untimed (the network fills up; one-off imports and
allocations happen here), then ``--steps`` training steps are timed: acting, the wrapped
env's step (risk posterior, shield when on), recording and the updates that fall in the
window (amortised, as in training). Written atomically to
``benchmarks/results/train_throughput.json``: env steps and agent-steps per wall second and
per CPU second, mean / min / max agents, the vehicles in SUMO, the modules first imported
inside the window (expected: none), torch's import time in a fresh interpreter, and the
load average before and after.

``--row METHOD on|off SHARE`` measures that one row and prints it as one JSON line (what
``benchmarks/train_throughput_ab.py`` runs, under each build's ``PYTHONPATH``, to compare two
builds in one run); ``--calibrate-row METHOD on|off FIRST_SHARE`` runs only the calibration
of one row and prints the share found (what that script runs with ``--calibrate-new``).

Usage: python benchmarks/train_throughput.py [--steps 600] [--warmup-s 60] [--controlled 10]
       [--tolerance 0.05] [--max-probes 8] [--methods ...] [--av-share S]
       [--row METHOD on|off SHARE] [--calibrate-row METHOD on|off FIRST_SHARE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.learners import METHODS
from rarl_safe.learners.run import RunSpec, Trainer
from scenarios.sumo import World

SCENARIO, DEMAND, SEED = "highway-merge-v0", "medium", 0
#: Shares closer than this are not told apart by the search (the demand draw changes with
#: the share, so the count is not continuous in it at finer resolution anyway).
SHARE_RESOLUTION = 0.002


def human_only_share(target: int, warmup_s: float, window_s: float) -> float:
    """First guess: ``target`` / vehicles present in the human-only world over the window."""
    with World(SCENARIO, np.random.default_rng(SEED), demand=DEMAND, av_share=0.0,
               duration_s=warmup_s + window_s + 10.0) as w:
        w.start()
        counts = []
        for k in range(round((warmup_s + window_s) / w.dt)):
            w.sumo.simulationStep()
            if k * w.dt >= warmup_s:
                counts.append(w.sumo.vehicle.getIDCount())
    return min(1.0, target / max(float(np.mean(counts)), 1.0))


def next_share(probes: list[tuple[float, float]], target: float) -> float | None:
    """Next AV share to probe given ``(share, mean agents)`` pairs; None when the bracket
    around ``target`` is narrower than :data:`SHARE_RESOLUTION`.

    The bracket is the lowest share measured above the target and the highest share below
    it that is smaller (``(0, 0)`` always holds: no AVs, no agents), so a count that is not
    monotone in the share still gives a valid bracket. Inside a bracket: linear
    interpolation kept off the ends by 10 % of its width; above every probe: proportional.
    """
    above = [p for p in probes if p[1] > target]
    hi = min(above) if above else None
    below = [p for p in [(0.0, 0.0), *probes] if p[1] < target and (hi is None or p[0] < hi[0])]
    lo = max(below)
    if hi is None:
        if lo[0] >= 1.0:
            raise ValueError(f"{lo[1]:.2f} agents at av_share 1.0: the target {target} "
                             "controlled vehicles is not reachable on this demand")
        return min(1.0, lo[0] * target / lo[1] if lo[1] > 0 else max(2 * lo[0], 0.05))
    width = hi[0] - lo[0]
    if width < SHARE_RESOLUTION:
        return None
    s = lo[0] + (target - lo[1]) * width / (hi[1] - lo[1])
    return float(np.clip(s, lo[0] + 0.1 * width, hi[0] - 0.1 * width))


def measure(method: str, shield: bool, share: float, steps: int, warmup_s: float,
            tmp: Path) -> dict[str, Any]:
    episode_s = warmup_s + steps * 0.1 + 30.0  # one episode covers warm-up and window
    spec = RunSpec(method=method, scenario=SCENARIO, demand=DEMAND, shield=shield, seed=SEED,
                   total_env_steps=10**9, eval_every_steps=10**9, eval_episodes=1,
                   episode_s=episode_s, av_share=share)
    tr = Trainer(spec, tmp / f"{method}-{shield}-{share:.6f}", None)
    col, algo = tr.collector, tr.algo
    n = 0
    try:
        while not col.running or tr.env.unwrapped.world.time_s < warmup_s:
            t, _ = col.step(algo.act, n + 1)
            if t is not None:
                n += 1
                algo.record(t)
                tr.update_while_ready()
        vehicle = tr.env.unwrapped.world.sumo.vehicle
        agents: list[int] = []
        vehicles = 0
        updates0, modules0 = tr.st.updates, set(sys.modules)
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            t, end = col.step(algo.act, n + 1)
            if end is not None:
                raise RuntimeError("the episode ended inside the timed window")
            assert t is not None
            n += 1
            agents.append(len(t))
            vehicles += vehicle.getIDCount()  # libsumo: a C call, well under a microsecond
            algo.record(t)
            tr.update_while_ready()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        imported = sorted(set(sys.modules) - modules0)
    finally:
        tr.close()
    total = sum(agents)
    return {"method": method, "shield": shield, "av_share": share, "steps": steps,
            "wall_s": wall, "cpu_s": cpu,
            "env_steps_per_s": steps / wall, "agent_steps_per_s": total / wall,
            "env_steps_per_cpu_s": steps / cpu, "agent_steps_per_cpu_s": total / cpu,
            "mean_agents": total / steps, "min_agents": min(agents),
            "max_agents": max(agents), "mean_vehicles": vehicles / steps,
            "updates_in_window": tr.st.updates - updates0, "imported_in_window": imported}


def calibrate(method: str, shield: bool, a: argparse.Namespace, first: float,
              tmp: Path) -> tuple[float, list[tuple[float, float]]]:
    """The probed share whose mean agents is nearest ``a.controlled``, and all probes."""
    probes: list[tuple[float, float]] = []
    share: float | None = first
    while share is not None and len(probes) < a.max_probes:
        share = round(share, 4)
        if any(p[0] == share for p in probes):
            break  # the search came back to a probed share: nothing left to learn
        got = measure(method, shield, share, a.steps, a.warmup_s, tmp)["mean_agents"]
        probes.append((share, got))
        print(f"  probe {method} shield={'on' if shield else 'off'}: av_share {share:.4f} "
              f"-> {got:.2f} agents", flush=True)
        if abs(got - a.controlled) <= a.tolerance * a.controlled:
            break
        share = next_share(probes, a.controlled)
    best = min(probes, key=lambda p: abs(p[1] - a.controlled))
    return best[0], probes


def torch_import_s() -> float:
    """``import torch`` in a fresh interpreter (the one-off cost every training process pays
    before its first step; here it is paid before any timed window)."""
    code = "import time; t = time.perf_counter(); import torch; print(time.perf_counter() - t)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300)
    return float(out.stdout.strip())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--warmup-s", type=float, default=60.0)
    ap.add_argument("--controlled", type=int, default=10)
    ap.add_argument("--tolerance", type=float, default=0.05,
                    help="calibration stops when the mean agents is within this fraction of "
                         "--controlled")
    ap.add_argument("--max-probes", type=int, default=8)
    ap.add_argument("--methods", nargs="*", default=list(METHODS))
    ap.add_argument("--av-share", type=float, default=None,
                    help="use this share in every row instead of calibrating")
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).parent / "results" / "train_throughput.json")
    ap.add_argument("--row", nargs=3, metavar=("METHOD", "SHIELD", "SHARE"), default=None,
                    help="measure one row (shield 'on' or 'off') and print it as JSON")
    ap.add_argument("--calibrate-row", nargs=3, metavar=("METHOD", "SHIELD", "FIRST_SHARE"),
                    default=None, help="calibrate one row's share from FIRST_SHARE and print "
                    "it with its probes as JSON")
    a = ap.parse_args()
    if a.calibrate_row is not None:
        method, shield, first = a.calibrate_row
        if shield not in ("on", "off"):
            raise SystemExit(f"--calibrate-row: shield must be 'on' or 'off', got {shield!r}")
        with tempfile.TemporaryDirectory(prefix="rarl_tp_") as tmp:
            share, probes = calibrate(method, shield == "on", a, float(first), Path(tmp))
        print("SHARE " + json.dumps({"av_share": share, "probes": probes}), flush=True)
        return
    if a.row is not None:
        method, shield, share = a.row
        if shield not in ("on", "off"):
            raise SystemExit(f"--row: shield must be 'on' or 'off', got {shield!r}")
        with tempfile.TemporaryDirectory(prefix="rarl_tp_") as tmp:
            r = measure(method, shield == "on", float(share), a.steps, a.warmup_s, Path(tmp))
        print("ROW " + json.dumps(r), flush=True)
        return
    if a.av_share is not None and not 0.0 < a.av_share <= 1.0:
        raise SystemExit(f"--av-share must be in (0, 1], got {a.av_share}")
    load_before = os.getloadavg()
    t_start = time.perf_counter()
    rows = []
    with tempfile.TemporaryDirectory(prefix="rarl_tp_") as tmp:
        guess = human_only_share(a.controlled, a.warmup_s, a.steps * 0.1)
        last = {False: guess, True: guess}  # warm start: the previous method's share
        for method in a.methods:
            cal: dict[bool, tuple[float, list[tuple[float, float]]]] = {}
            for shield in (False, True):
                if a.av_share is not None:
                    cal[shield] = (a.av_share, [])
                else:
                    cal[shield] = calibrate(method, shield, a, last[shield], Path(tmp))
                    last[shield] = cal[shield][0]
            for shield in (False, True):  # timed back to back: same load for the ratio
                share, probes = cal[shield]
                r = measure(method, shield, share, a.steps, a.warmup_s, Path(tmp))
                r["probes"] = probes
                r["within_10pct"] = abs(r["mean_agents"] - a.controlled) <= 0.1 * a.controlled
                rows.append(r)
                print(f"{method:8s} shield={'on ' if shield else 'off'} share {share:.4f}  "
                      f"{r['env_steps_per_s']:6.1f} env steps/s  "
                      f"{r['env_steps_per_cpu_s']:6.1f} per CPU s  "
                      f"{r['agent_steps_per_cpu_s']:6.0f} agent-steps per CPU s  "
                      f"agents {r['mean_agents']:.2f}  updates {r['updates_in_window']}",
                      flush=True)
    for r in rows:  # the ratio shield on / off of the same method, measured in this run
        off = next(x for x in rows if x["method"] == r["method"] and not x["shield"])
        for k in ("env_steps_per_s", "env_steps_per_cpu_s", "agent_steps_per_s",
                  "agent_steps_per_cpu_s"):
            r[f"{k}_ratio_to_unshielded"] = r[k] / off[k]
    out = {"scenario": SCENARIO, "demand": DEMAND, "target_controlled": a.controlled,
           "tolerance": a.tolerance, "av_share_given": a.av_share,
           "warmup_s": a.warmup_s, "steps": a.steps,
           "load_average_before": load_before, "load_average_after": os.getloadavg(),
           "run_wall_s": time.perf_counter() - t_start, "torch_import_s": torch_import_s(),
           "command": "python benchmarks/train_throughput.py " + " ".join(sys.argv[1:]),
           "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                       "platform": platform.platform()},
           "results": rows}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = a.out.with_name(f".{a.out.name}.tmp")
    tmp_path.write_text(json.dumps(out, indent=1))
    os.replace(tmp_path, a.out)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

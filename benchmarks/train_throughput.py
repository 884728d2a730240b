"""Environment steps per second of training, every method, with and without the shield.

Medium-demand ``highway-merge-v0`` with about ``--controlled`` (10) controlled vehicles:
``av_share`` is calibrated first (human-only world: share = controlled / vehicles present
over the timed window), then corrected once by a shielded probe run with an untrained
policy. Then for every method and shield setting, in one run and
the same process: a trainer (:class:`rarl_safe.learners.run.Trainer`, shipped config, one
process) runs ``--warmup-s`` of simulated time untimed (the network fills up), then
``--steps`` training steps are timed: acting, the wrapped env's step (risk posterior,
shield when on), recording and the updates that fall in the window (amortised, as in
training). Written atomically to ``benchmarks/results/train_throughput.json`` with the mean
number of agents per timed step and agent-steps per second: without the shield the untrained
policies crash and collided vehicles leave the network, so fewer agents remain than with it.

Usage: python benchmarks/train_throughput.py [--steps 600] [--warmup-s 60] [--controlled 10]
       [--av-share S]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.learners import METHODS
from rarl_safe.learners.run import RunSpec, Trainer
from scenarios.sumo import World

SCENARIO, DEMAND, SEED = "highway-merge-v0", "medium", 0


def calibrate_share(target: int, warmup_s: float, window_s: float) -> float:
    """Share of AVs giving ``target`` controlled vehicles on average over the timed window
    (vehicles of the human-only world counted from ``warmup_s`` to ``warmup_s + window_s``)."""
    with World(SCENARIO, np.random.default_rng(SEED), demand=DEMAND, av_share=0.0,
               duration_s=warmup_s + window_s + 10.0) as w:
        w.start()
        counts = []
        for k in range(round((warmup_s + window_s) / w.dt)):
            w.sumo.simulationStep()
            if k * w.dt >= warmup_s:
                counts.append(w.sumo.vehicle.getIDCount())
    return min(1.0, target / max(float(np.mean(counts)), 1.0))


def measure(method: str, shield: bool, share: float, steps: int, warmup_s: float,
            tmp: Path) -> dict[str, Any]:
    episode_s = warmup_s + steps * 0.1 + 30.0  # one episode covers warm-up and window
    spec = RunSpec(method=method, scenario=SCENARIO, demand=DEMAND, shield=shield, seed=SEED,
                   total_env_steps=10**9, eval_every_steps=10**9, eval_episodes=1,
                   episode_s=episode_s, av_share=share)
    tr = Trainer(spec, tmp / f"{method}-{shield}", None)
    col, algo = tr.collector, tr.algo
    n = 0
    try:
        while not col.running or tr.env.unwrapped.world.time_s < warmup_s:
            t, _ = col.step(algo.act, n + 1)
            if t is not None:
                n += 1
                algo.record(t)
                tr.update_while_ready()
        agents, updates0 = 0, tr.st.updates
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            t, end = col.step(algo.act, n + 1)
            if end is not None:
                raise RuntimeError("the episode ended inside the timed window")
            assert t is not None
            n += 1
            agents += len(t)
            algo.record(t)
            tr.update_while_ready()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        tr.close()
    return {"method": method, "shield": shield, "steps": steps, "wall_s": wall, "cpu_s": cpu,
            "env_steps_per_s": steps / wall, "agent_steps_per_s": agents / wall,
            "env_steps_per_cpu_s": steps / cpu, "agent_steps_per_cpu_s": agents / cpu,
            "mean_agents": agents / steps,
            "updates_in_window": tr.st.updates - updates0}


def calibrated(a: argparse.Namespace, tmp: Path) -> float:
    """Human-only estimate, then one proportional correction from a shielded probe run with
    an untrained policy (AVs do not drive like the humans the first estimate counted)."""
    share = calibrate_share(a.controlled, a.warmup_s, a.steps * 0.1)
    probe = measure("mappo", True, share, a.steps, a.warmup_s, tmp / "probe")
    print(f"probe: {probe['mean_agents']:.1f} agents at av_share {share:.3f}", flush=True)
    return min(1.0, share * a.controlled / max(probe["mean_agents"], 1.0))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--warmup-s", type=float, default=60.0)
    ap.add_argument("--controlled", type=int, default=10)
    ap.add_argument("--methods", nargs="*", default=list(METHODS))
    ap.add_argument("--av-share", type=float, default=None,
                    help="use this share instead of calibrating (the number of AVs present "
                         "depends on the share non-linearly: the demand draw changes with it)")
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).parent / "results" / "train_throughput.json")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="rarl_tp_") as tmp:
        share = a.av_share if a.av_share is not None else calibrated(a, Path(tmp))
        print(f"av_share {share:.3f}", flush=True)
        for method in a.methods:
            for shield in (False, True):
                r = measure(method, shield, share, a.steps, a.warmup_s, Path(tmp))
                rows.append(r)
                print(f"{method:8s} shield={'on ' if shield else 'off'} "
                      f"{r['env_steps_per_s']:7.1f} env steps/s  "
                      f"{r['env_steps_per_cpu_s']:7.1f} per CPU s  "
                      f"agents {r['mean_agents']:.1f}  updates {r['updates_in_window']}",
                      flush=True)
    for r in rows:  # the ratio shield on / off of the same method, measured in this run
        off = next(x for x in rows if x["method"] == r["method"] and not x["shield"])
        r["ratio_to_unshielded"] = r["env_steps_per_s"] / off["env_steps_per_s"]
        r["cpu_ratio_to_unshielded"] = r["env_steps_per_cpu_s"] / off["env_steps_per_cpu_s"]
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    out = {"scenario": SCENARIO, "demand": DEMAND, "av_share": share,
           "av_share_given": a.av_share is not None, "load_average": load,
           "target_controlled": a.controlled, "warmup_s": a.warmup_s,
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

"""The safety wrapper's own CPU time per step against SUMO's ``simulationStep`` (issue 16).

The shielded, risk-annotated env (:class:`rarl_safe.wrappers.ShieldedParallelEnv`, shield on)
runs ``--warmup-s`` of simulated time, then ``--steps`` timed steps, every agent proposing
the IDM acceleration (keep lane), as ``benchmarks/env_step.py``'s wrapper measurement does.
Unlike that script it reads the thread's CPU clock (``time.thread_time``; libsumo runs in
the same thread), so the figures stay meaningful on a loaded machine: the wrapper's own time
is ``wrapper.step`` minus the inner ``env.step``, SUMO's is the time inside
``simulationStep``; the stages (scene adaptation, ``Shield.filter``, risk update, barrier
values) are timed the same way. Wall-clock times are recorded beside them.

``--baseline DIR`` compares two builds: this script runs itself in fresh interpreters with
``DIR`` and then this checkout first on ``PYTHONPATH``, alternating (A B, then B A) over
``--repeats``, and keeps each build's least wrapper / simulationStep ratio per scenario.

Usage: python benchmarks/safety_wrapper.py [--scenarios ...] [--steps 300] [--repeats 2]
       [--baseline OTHER_CHECKOUT] [--out benchmarks/results/safety_wrapper.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
#: AV shares giving about 20 controlled vehicles at medium demand after 100 s (seed 0);
#: the controlled count actually reached is recorded with every row.
DEFAULT_SHARES = {"highway-merge-v0": 0.26, "intersection-v0": 0.75, "roundabout-v0": 0.7}
SEED = 0
TARGET = 0.5


def measure(sid: str, share: float, warmup_s: float, steps: int) -> dict[str, Any]:
    """One run of the wrapped env in this interpreter (the build on ``sys.path``)."""
    import libsumo

    import rarl_safe.shielded_sumo.safety_filter as sf
    from rarl_safe.shield import shield as shield_mod
    from rarl_safe.shielded_sumo import adapter as adapter_mod
    from rarl_safe.wrappers import ShieldedParallelEnv
    from scenarios import make
    from scenarios.sumo.reference import idm_accel

    cpu = time.thread_time
    timing: dict[str, float] = {}
    timed = [False]

    def timer(name: str, fn: Any) -> Any:
        def run(*args: Any, **kwargs: Any) -> Any:
            t0 = cpu()
            try:
                return fn(*args, **kwargs)
            finally:
                if timed[0] or name in ("env", "sumo"):
                    timing[name] = timing.get(name, 0.0) + cpu() - t0
        return run

    patches = [(sf.SumoSafetyFilter, "update_risk"), (sf.SumoSafetyFilter, "barrier_m"),
               (adapter_mod.SceneAdapter, "__call__"), (shield_mod.Shield, "filter")]
    saved = [(cls, name, getattr(cls, name)) for cls, name in patches]
    names = {"update_risk": "risk_update", "barrier_m": "barrier", "__call__": "adaptation",
             "filter": "shield_filter"}
    for cls, name, fn in saved:
        setattr(cls, name, timer(names[name], fn))
    real_sim = libsumo.simulationStep
    libsumo.simulationStep = timer("sumo", real_sim)
    v0 = 30.0 if sid.startswith("highway") else 13.0
    inner = make(sid, demand="medium", av_share=share, seed=SEED,
                 episode_s=warmup_s + steps * 0.1 + 60.0)
    inner_step = inner.step
    inner.step = timer("env", inner_step)  # type: ignore[method-assign]
    env = ShieldedParallelEnv(inner, shield=True, seed=SEED)
    own_cpu = own_wall = sumo_cpu = 0.0
    ctrl: list[int] = []
    try:
        env.reset(seed=SEED)
        k = 0
        while env.agents and k < round(warmup_s / 0.1) + steps:
            sc = inner.world.scene
            assert sc is not None
            acc = idm_accel(sc, v0)
            idx = sc.index()
            actions = {a: np.array([acc[idx[a]], 0.0]) for a in env.agents}
            timed[0] = inner.world.time_s >= warmup_s
            timing["env"] = timing["sumo"] = 0.0
            w0, c0 = time.perf_counter(), cpu()
            env.step(actions)
            c1, w1 = cpu(), time.perf_counter()
            if timed[0]:
                own_cpu += (c1 - c0) - timing["env"]
                own_wall += w1 - w0  # includes the env: the wall clock is for reference only
                sumo_cpu += timing["sumo"]
                ctrl.append(len(env.agents))
            k += 1
    finally:
        libsumo.simulationStep = real_sim
        for cls, name, fn in saved:
            setattr(cls, name, fn)
        env.close()
    n = max(len(ctrl), 1)
    return {"scenario": sid, "av_share": share, "timed_steps": len(ctrl),
            "controlled_mean": float(np.mean(ctrl)) if ctrl else 0.0,
            "wrapper_cpu_us": own_cpu / n * 1e6, "sumo_step_cpu_us": sumo_cpu / n * 1e6,
            "wrapper_over_sumo_step": own_cpu / sumo_cpu if sumo_cpu else float("nan"),
            "wrapped_step_wall_us": own_wall / n * 1e6,
            "stages_cpu_us": {k: v / n * 1e6 for k, v in timing.items()
                              if k not in ("env", "sumo")}}


def _child(build: Path, sid: str, share: float, warmup_s: float, steps: int) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(build))
    out = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--child", sid, str(share),
         str(warmup_s), str(steps)], env=env, cwd=build, check=True, capture_output=True,
        text=True)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=list(DEFAULT_SHARES))
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--warmup-s", type=float, default=100.0)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--baseline", type=Path, default=None,
                    help="another checkout to compare with (alternating fresh interpreters)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "safety_wrapper.json")
    ap.add_argument("--child", nargs=4, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        sid, share, warmup_s, steps = args.child
        print(json.dumps(measure(sid, float(share), float(warmup_s), int(steps))))
        return
    builds = {"new": ROOT} if args.baseline is None else {"baseline": args.baseline.resolve(),
                                                          "new": ROOT}
    load_before = os.getloadavg()
    start = time.time()
    rows = []
    for sid in args.scenarios:
        share = DEFAULT_SHARES.get(sid, 0.3)
        runs: dict[str, list[dict[str, Any]]] = {b: [] for b in builds}
        for rep in range(args.repeats):
            order = list(builds) if rep % 2 == 0 else list(builds)[::-1]
            for b in order:
                runs[b].append(_child(builds[b], sid, share, args.warmup_s, args.steps))
        row: dict[str, Any] = {"scenario": sid, "av_share": share, "runs": runs}
        for b, got in runs.items():
            best = min(got, key=lambda r: r["wrapper_over_sumo_step"])
            row[b] = best
            print(f"{sid:<18}{b:<9} ctrl {best['controlled_mean']:5.1f}  wrapper "
                  f"{best['wrapper_cpu_us']:7.0f} us  simulationStep "
                  f"{best['sumo_step_cpu_us']:7.0f} us  ratio "
                  f"{best['wrapper_over_sumo_step']:.2f}", flush=True)
        if "baseline" in row:
            row["wrapper_cpu_speedup"] = (row["baseline"]["wrapper_cpu_us"]
                                          / row["new"]["wrapper_cpu_us"])
        rows.append(row)
    out = {"benchmark": "safety_wrapper", "clock": "thread CPU time", "seed": SEED,
           "demand": "medium", "steps": args.steps, "warmup_s": args.warmup_s,
           "repeats": args.repeats, "target_wrapper_over_sumo_step": TARGET,
           "load_average_before": list(load_before), "load_average_after": list(os.getloadavg()),
           "run_wall_s": time.time() - start, "cpus": os.cpu_count(), "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    tmp.replace(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

"""Training throughput with ``n_workers=2`` against one process, same method and load.

For ``--workers`` 1 and then 2 (and back to 1, ``--repeats`` times, alternating), a trainer
of ``--method`` (shield on, medium-demand ``highway-merge-v0``, ``--av-share``) is built and
trained ``--warmup-steps`` environment steps untimed (the workers' start-up: spawning,
imports, the first episodes), then ``--steps`` more are timed in wall-clock seconds: acting,
stepping, the transfer of the transitions and the updates, everything ``train`` does. The
start-up (building the trainer plus the warm-up steps) is reported per run, with whether
``torch._dynamo`` was imported in the main process (it should not be: the learners' Adam
avoids it). Written atomically to ``benchmarks/results/parallel_workers.json`` with the load
average before and after; the target is ``speedup`` (2 workers / 1) >= 1.7 on 2 cores.

Usage: python benchmarks/parallel_workers.py [--method mappo] [--steps 2048]
       [--warmup-steps 512] [--repeats 2] [--av-share 0.18] [--out FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from rarl_safe.learners.run import RunSpec, Trainer


def run(method: str, workers: int, share: float, warmup_steps: int, steps: int,
        tmp: Path) -> dict[str, Any]:
    spec = RunSpec(method=method, scenario="highway-merge-v0", demand="medium", shield=True,
                   seed=0, total_env_steps=warmup_steps, eval_every_steps=10**9,
                   eval_episodes=1, episode_s=120.0, av_share=share, n_workers=workers)
    t0 = time.perf_counter()
    if workers > 1:
        from rarl_safe.learners.parallel import ParallelTrainer

        tr: Trainer = ParallelTrainer(spec, tmp / f"w{workers}-{time.time_ns()}", None)
    else:
        tr = Trainer(spec, tmp / f"w{workers}-{time.time_ns()}", None)
    tr.checkpoint_every_s = math.inf  # no checkpoint writes inside the window
    try:
        tr.train()
        startup = time.perf_counter() - t0
        done = tr.st.env_steps
        tr.spec = dataclasses.replace(spec, total_env_steps=done + steps)
        t1, c1 = time.perf_counter(), time.process_time()
        tr.train()
        wall, cpu_main = time.perf_counter() - t1, time.process_time() - c1
        timed = tr.st.env_steps - done
    finally:
        tr.close()
    return {"workers": workers, "steps": timed, "wall_s": wall, "main_cpu_s": cpu_main,
            "env_steps_per_s": timed / wall, "startup_s": startup,
            "dynamo_imported": "torch._dynamo" in sys.modules,
            "load_average_1min": os.getloadavg()[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="mappo")
    ap.add_argument("--steps", type=int, default=2048)
    ap.add_argument("--warmup-steps", type=int, default=512)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--av-share", type=float, default=0.18)
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).parent / "results" / "parallel_workers.json")
    a = ap.parse_args()
    load_before = os.getloadavg()
    runs: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix="rarl_pw_") as tmp:
        for rep in range(a.repeats):
            for w in ((1, 2) if rep % 2 == 0 else (2, 1)):
                r = run(a.method, w, a.av_share, a.warmup_steps, a.steps, Path(tmp))
                runs.append(r)
                print(f"workers {w}: {r['env_steps_per_s']:.1f} env steps/s "
                      f"(start-up {r['startup_s']:.1f} s, load {r['load_average_1min']:.1f})",
                      flush=True)
    best = {w: max(r["env_steps_per_s"] for r in runs if r["workers"] == w) for w in (1, 2)}
    out = {"method": a.method, "av_share": a.av_share, "steps": a.steps,
           "warmup_steps": a.warmup_steps, "repeats": a.repeats,
           "env_steps_per_s": {str(w): v for w, v in best.items()},
           "speedup": best[2] / best[1], "target_speedup": 1.7,
           "target_met": best[2] / best[1] >= 1.7,
           "load_average_before": load_before, "load_average_after": os.getloadavg(),
           "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                       "platform": platform.platform()},
           "runs": runs}
    print(f"speedup {out['speedup']:.2f} (target 1.7)")
    a.out.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = a.out.with_name(f".{a.out.name}.tmp")
    tmp_path.write_text(json.dumps(out, indent=1))
    os.replace(tmp_path, a.out)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

"""Per-step costs of a comparison run, measured, for the wall-time estimate of a profile.

For every scenario family (medium demand), in one process and one run:

* the warm start: ``rarl-safe pretrain`` (:func:`rarl_safe.learners.imitation.pretrain`) with
  ``--pretrain-steps`` demonstration steps, timed whole (collection, DAgger, fitting and its
  two held-out drives), reported as CPU-seconds per demonstration step;
* the start-up of a fresh worker process (importing the trainer), CPU-seconds of a child;
* for each method of ``--methods`` and the shield on and off, a real trainer
  (:class:`rarl_safe.learners.run.Trainer`, shipped configs, warm-started from that pretrain
  run): its construction (the warm-start fit), then ``--train-steps`` training steps
  (acting, the wrapped env's step, recording, the updates that fall in the window, episode
  resets), then one evaluation episode of the profiles' evaluation length (90 s warm-up +
  120 s measured), each timed in CPU-seconds of this process (libsumo runs in-process, so
  SUMO's time counts; CPU time is what two busy cores divide, and it is far less noisy than
  wall time on a shared machine).

Written atomically to ``benchmarks/results/compare_cost.json`` (with the load average
before and after), with ``estimates``: :func:`rarl_safe.experiments.budget.estimate` of the
``quick`` and ``standard`` profiles on 2 idle cores (``rarl-safe compare --profile P
--estimate`` prints the same for any profile and core count; ``--estimates-only`` recomputes
them after a profile changed, without measuring again).

Usage: python benchmarks/compare_cost.py [--train-steps 1200] [--pretrain-steps 1200]
       [--methods mappo drarl] [--scenarios ...] [--out benchmarks/results/compare_cost.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from rarl_safe._io import write_json_atomic
from rarl_safe.experiments.profiles import SCENARIOS


def _cpu() -> float:
    return time.process_time()


def startup_cpu_s() -> float:
    """CPU-seconds a fresh worker process spends importing the trainer (paid once per run)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", "import rarl_safe.learners.run, "
                    "rarl_safe.learners.evaluation"], check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def measure_family(scenario: str, methods: list[str], train_steps: int,
                   pretrain_steps: int, work: Path) -> dict[str, Any]:
    from rarl_safe.learners.imitation import PretrainSpec, pretrain
    from rarl_safe.learners.run import RunSpec, Trainer

    init = work / f"pretrain-{scenario}"
    t0 = _cpu()
    pretrain(PretrainSpec(scenario=scenario, demand="medium", steps=pretrain_steps,
                          dagger_rounds=3), init)
    pretrain_cpu = _cpu() - t0
    rows = []
    for method in methods:
        for shield in (True, False):
            spec = RunSpec(method, scenario, "medium", shield, 0, train_steps, train_steps, 1,
                           init=str(init))
            t0 = _cpu()
            trainer = Trainer(spec, work / f"{method}-{scenario}-{shield}", None)
            setup_cpu = _cpu() - t0
            try:
                t0 = _cpu()
                trainer.train()
                train_cpu = _cpu() - t0
                steps = trainer.st.env_steps
                t0 = _cpu()
                trainer.evaluate()
                eval_cpu = _cpu() - t0
                ev = trainer.st.evaluations[-1]
            finally:
                trainer.close()
            eval_steps = round((spec.eval_warmup_s + spec.eval_measure_s) / 0.1)
            rows.append({
                "method": method, "shield": shield, "train_steps": steps,
                "setup_cpu_s": setup_cpu, "train_cpu_s": train_cpu,
                "train_cpu_s_per_step": train_cpu / steps,
                "eval_steps": eval_steps, "eval_cpu_s": eval_cpu,
                "eval_cpu_s_per_step": eval_cpu / eval_steps,
                "eval_return": ev.get("return_mean"), "updates": trainer.st.updates,
            })
            print(rows[-1], flush=True)
    return {"scenario": scenario, "pretrain_steps": pretrain_steps,
            "pretrain_cpu_s": pretrain_cpu,
            "pretrain_cpu_s_per_step": pretrain_cpu / pretrain_steps, "runs": rows}


def estimates(costs: dict[str, Any]) -> dict[str, Any]:
    """The wall time of the quick (demo) and standard profiles on 2 idle cores."""
    from rarl_safe.experiments.budget import estimate
    from rarl_safe.experiments.profiles import PROFILES

    out = {}
    for name, scratch in (("quick", False), ("standard", False), ("standard", True)):
        got = estimate(PROFILES[name], costs, cores=2, from_scratch=scratch)
        out[name + ("_from_scratch" if scratch else "")] = {
            "runs": got.runs, "tasks": got.tasks, "cpu_h": got.cpu_s / 3600,
            "wall_h_2_cores": got.wall_s / 3600, "wall_min_2_cores": got.wall_s / 60,
            "unmeasured_methods": list(got.unmeasured_methods)}
    return out


def per_step_summary(costs: dict[str, Any]) -> dict[str, float]:
    """Ranges of the per-step costs over every measured row, in CPU-milliseconds."""
    rows = [r for f in costs["families"] for r in f["runs"]]
    out = {}
    for name, key in (("train", "train_cpu_s_per_step"), ("eval", "eval_cpu_s_per_step")):
        values = [1e3 * float(r[key]) for r in rows]
        out[f"{name}_ms_min"], out[f"{name}_ms_max"] = min(values), max(values)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    ap.add_argument("--train-steps", type=int, default=1200)
    ap.add_argument("--pretrain-steps", type=int, default=1200)
    ap.add_argument("--methods", nargs="+", default=["mappo", "drarl"])
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/compare_cost.json"))
    ap.add_argument("--estimates-only", action="store_true",
                    help="recompute the estimates of --out from its measurements (after a "
                    "profile changed) without measuring again")
    args = ap.parse_args()
    if args.estimates_only:
        from rarl_safe._io import read_json

        stored: dict[str, Any] = read_json(args.out)
        write_json_atomic(args.out, {**stored, "summary": per_step_summary(stored),
                                      "estimates": estimates(stored)}, indent=1)
        print(f"wrote {args.out}")
        return
    load_before = os.getloadavg()
    start = time.perf_counter()
    startup = startup_cpu_s()
    with tempfile.TemporaryDirectory() as tmp:
        families = [measure_family(s, args.methods, args.train_steps, args.pretrain_steps,
                                   Path(tmp)) for s in args.scenarios]
    costs: dict[str, Any] = {
        "benchmark": "compare_cost", "cpu": platform.processor() or platform.machine(),
        "cores": os.cpu_count(), "load_before": load_before, "load_after": os.getloadavg(),
        "wall_s": time.perf_counter() - start, "train_steps": args.train_steps,
        "startup_cpu_s": startup, "families": families,
    }
    write_json_atomic(args.out, {**costs, "summary": per_step_summary(costs),
                                      "estimates": estimates(costs)}, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

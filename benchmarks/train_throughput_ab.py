"""Training throughput of this build against another one, measured in one run, alternating.

Every row of ``benchmarks/train_throughput.py`` (method x shield, about 10 controlled
vehicles) is measured by that script's ``--row`` mode in a fresh interpreter, once per build
and ``--repeats`` times, the builds alternating (A B, then B A, ...) so that both see the same
load. A build is a checkout directory put first on ``PYTHONPATH``: this one (the parent of
``benchmarks/``) and ``--baseline DIR`` (e.g. ``git worktree add ../base c896ccc``; the older
layout is fine, only the trainer's public API is used). Both run in the interpreter running
this script and the script file of *this* build (so both are timed by the same code).

The AV share of each row comes from ``--shares-from`` (a previous ``train_throughput.json``,
whose calibration found the share giving about 10 agents; the outputs of the two builds are
identical for a seed, so a share gives both the same agents) or ``--av-share``. A row's
figure is the fastest of its repeats (env steps per CPU second of the training process); the
ratio new / baseline and whether it reaches ``--target`` are written, with the load average
before and after, atomically to ``--out`` (default
``benchmarks/results/train_throughput_ab.json``).

With ``--calibrate-new`` the new build's share of every row is calibrated first, under the
new build, to the same number of agents (``train_throughput.py --calibrate-row``, starting
from the baseline's share): needed when the builds' traffic differs for one share (the
demand generator changed after ``c896ccc``, so one share gives the builds different agents).
Each row then records both shares and both builds' mean agents.

Usage: python benchmarks/train_throughput_ab.py --baseline DIR [--shares-from FILE]
       [--av-share S] [--repeats 2] [--steps 600] [--warmup-s 60] [--methods ...]
       [--new-first] [--calibrate-new] [--target 3.0] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
NEW_ROOT = HERE.parent
SCRIPT = HERE / "train_throughput.py"
METHODS = ("drarl", "rarl-ac", "mappo-l", "macpo", "biac", "mappo")


def _script_json(root: Path, args: list[str], prefix: str, what: str,
                 timeout_s: int) -> dict[str, Any]:
    """Run ``train_throughput.py ARGS`` with ``root`` first on the path; the JSON of its last
    output line starting with ``prefix``."""
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, str(SCRIPT), *args], env=env, cwd=root,
                         capture_output=True, text=True, timeout=timeout_s)
    if out.returncode != 0:
        raise RuntimeError(f"{what} failed under {root.name}:\n{out.stderr[-3000:]}")
    line = next(x for x in reversed(out.stdout.splitlines()) if x.startswith(prefix))
    got: dict[str, Any] = json.loads(line[len(prefix):])
    return got


def run_row(root: Path, method: str, shield: bool, share: float, steps: int,
            warmup_s: float) -> dict[str, Any]:
    """One row measured by ``train_throughput.py --row`` with ``root`` first on the path."""
    args = ["--row", method, "on" if shield else "off", f"{share}", "--steps", str(steps),
            "--warmup-s", str(warmup_s)]
    return _script_json(root, args, "ROW ", f"row {method} shield={shield}", 1800)


def calibrate_row(root: Path, method: str, shield: bool, first: float, steps: int,
                  warmup_s: float) -> dict[str, Any]:
    """The share giving about 10 agents under the build at ``root`` (its own traffic)."""
    args = ["--calibrate-row", method, "on" if shield else "off", f"{first}", "--steps",
            str(steps), "--warmup-s", str(warmup_s)]
    return _script_json(root, args, "SHARE ", f"calibration {method} shield={shield}", 3600)


def shares_from(path: Path) -> dict[tuple[str, bool], float]:
    data = json.loads(path.read_text())
    return {(r["method"], bool(r["shield"])): float(r["av_share"]) for r in data["results"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, required=True)
    ap.add_argument("--shares-from", type=Path,
                    default=HERE / "results" / "train_throughput.json")
    ap.add_argument("--av-share", type=float, default=None)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--warmup-s", type=float, default=60.0)
    ap.add_argument("--methods", nargs="*", default=list(METHODS))
    ap.add_argument("--shields", nargs="*", default=["off", "on"], choices=["off", "on"])
    ap.add_argument("--new-first", action="store_true",
                    help="start every row with the new build (default: the baseline)")
    ap.add_argument("--calibrate-new", action="store_true",
                    help="calibrate the new build's share per row to the same ~10 agents "
                    "(needed when the builds' traffic differs for one share)")
    ap.add_argument("--target", type=float, default=3.0)
    ap.add_argument("--out", type=Path, default=HERE / "results" / "train_throughput_ab.json")
    a = ap.parse_args()
    base_root = a.baseline.resolve()
    if not (base_root / "rarl_safe").is_dir():
        raise SystemExit(f"--baseline {a.baseline}: no rarl_safe package there")
    shares = {} if a.av_share is not None else shares_from(a.shares_from)
    builds = {"new": NEW_ROOT, "baseline": base_root}
    load_before, t0 = os.getloadavg(), time.perf_counter()
    rows = []
    for method in a.methods:
        for shield in (s == "on" for s in a.shields):
            share = a.av_share if a.av_share is not None else shares[(method, shield)]
            row_share = {"new": share, "baseline": share}
            calibration = None
            if a.calibrate_new:
                calibration = calibrate_row(NEW_ROOT, method, shield, share, a.steps,
                                            a.warmup_s)
                row_share["new"] = float(calibration["av_share"])
            runs: dict[str, list[dict[str, Any]]] = {"new": [], "baseline": []}
            for rep in range(a.repeats):
                order = ("baseline", "new") if (rep + a.new_first) % 2 == 0 else (
                    "new", "baseline")
                for b in order:
                    r = run_row(builds[b], method, shield, row_share[b], a.steps, a.warmup_s)
                    r["load_average_1min"] = os.getloadavg()[0]
                    runs[b].append(r)
                    print(f"{method:8s} shield={'on ' if shield else 'off'} {b:8s} "
                          f"{r['env_steps_per_cpu_s']:7.1f} env steps per CPU s  agents "
                          f"{r['mean_agents']:.2f}  load {r['load_average_1min']:.1f}",
                          flush=True)
            best = {b: max(x["env_steps_per_cpu_s"] for x in v) for b, v in runs.items()}
            ratio = best["new"] / best["baseline"]
            same_agents = {round(x["mean_agents"], 6) for v in runs.values() for x in v}
            rows.append({"method": method, "shield": shield, "av_share": share,
                         "av_share_by_build": row_share, "new_calibration": calibration,
                         "mean_agents": runs["new"][0]["mean_agents"],
                         "mean_agents_by_build": {b: v[0]["mean_agents"]
                                                  for b, v in runs.items()},
                         "agents_identical_across_builds": len(same_agents) == 1,
                         "new_env_steps_per_cpu_s": best["new"],
                         "baseline_env_steps_per_cpu_s": best["baseline"],
                         "ratio": ratio, "target_met": ratio >= a.target, "runs": runs})
            print(f"  -> ratio {ratio:.2f} (target {a.target})", flush=True)
    out = {"baseline": base_root.name, "target_ratio": a.target, "repeats": a.repeats,
           "new_first": a.new_first,
           "steps": a.steps, "warmup_s": a.warmup_s,
           "load_average_before": load_before, "load_average_after": os.getloadavg(),
           "run_wall_s": time.perf_counter() - t0,
           "command": "python benchmarks/train_throughput_ab.py " + " ".join(
               x if not x.startswith("/") else Path(x).name for x in sys.argv[1:]),
           "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                       "platform": platform.platform()},
           "results": rows}
    a.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = a.out.with_name(f".{a.out.name}.tmp")
    tmp.write_text(json.dumps(out, indent=1))
    os.replace(tmp, a.out)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()

"""The env step of two builds, alternating in fresh interpreters: the same-run speed-up of the
world/env layer (scene collection, observations, rewards, costs, PettingZoo dicts).

Each repeat runs :func:`env_step.run_env` (this checkout's ``benchmarks/env_step.py``: the
agents drive the reference IDM, ``--steps`` timed ``env.step`` calls after ``--warmup-s``) on
every scenario in a fresh interpreter with the baseline checkout first on ``PYTHONPATH``, then
with the new one (B A on every second repeat), same AV shares (``--shares-from``, the
calibrated ``env_step`` result), same seed: both builds control the same vehicles (checked).
The median env step per build and scenario and their ratio new / baseline are written
(atomically) as JSON with the load average before and after.

Usage: python benchmarks/env_step_ab.py --baseline ../base [--new .] [--repeats 4]
       [--steps 300] [--warmup-s 60] [--out benchmarks/results/env_step_ab.json]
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
CHILD = """
import json, sys
sys.path.insert(0, {bench!r})
import env_step as es
out = {{}}
for sid, share in {shares!r}.items():
    t, ctrl, _, _ = es.run_env(sid, "medium", share, {warmup!r}, {steps!r})
    out[sid] = [t * 1e6, ctrl]
print("RESULT " + json.dumps(out))
"""


def _run(build: Path, shares: dict[str, float], warmup_s: float, steps: int) -> dict[str, Any]:
    code = CHILD.format(bench=str(HERE), shares=shares, warmup=warmup_s, steps=steps)
    env = {**os.environ, "PYTHONPATH": str(build)}
    done = subprocess.run([sys.executable, "-c", code], env=env, cwd=build, check=True,
                          capture_output=True, text=True)
    line = [x for x in done.stdout.splitlines() if x.startswith("RESULT ")][-1]
    got: dict[str, Any] = json.loads(line[len("RESULT "):])
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, required=True)
    ap.add_argument("--new", type=Path, default=HERE.parent)
    ap.add_argument("--repeats", type=int, default=4)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--warmup-s", type=float, default=60.0)
    ap.add_argument("--shares-from", type=Path, default=HERE / "results" / "env_step_medium.json")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "env_step_ab.json")
    args = ap.parse_args()
    shares = {r["scenario"]: float(r["av_share"])
              for r in json.loads(args.shares_from.read_text())["rows"]}
    builds = {"baseline": args.baseline.resolve(), "new": args.new.resolve()}
    load_before = os.getloadavg()
    t0 = time.time()
    runs: dict[str, list[dict[str, Any]]] = {"baseline": [], "new": []}
    for rep in range(args.repeats):
        order = ("baseline", "new") if rep % 2 == 0 else ("new", "baseline")
        for name in order:
            got = _run(builds[name], shares, args.warmup_s, args.steps)
            runs[name].append(got)
            print(f"repeat {rep} {name}: " + ", ".join(
                f"{sid} {v[0]:.0f} us" for sid, v in got.items()), flush=True)
    rows = []
    for sid in shares:
        base = [r[sid][0] for r in runs["baseline"]]
        new = [r[sid][0] for r in runs["new"]]
        ctrl = {r[sid][1] for rs in runs.values() for r in rs}
        rows.append({"scenario": sid, "av_share": shares[sid],
                     "controlled_mean": float(np.mean(list(ctrl))),
                     "same_agents_both_builds": len(ctrl) == 1,
                     "baseline_env_step_us": base, "new_env_step_us": new,
                     "baseline_median_us": float(np.median(base)),
                     "new_median_us": float(np.median(new)),
                     "new_over_baseline": float(np.median(new) / np.median(base))})
        print(f"{sid:18s} baseline {rows[-1]['baseline_median_us']:7.0f} us  new "
              f"{rows[-1]['new_median_us']:7.0f} us  new/baseline "
              f"{rows[-1]['new_over_baseline']:.2f}")
    out = {"repeats": args.repeats, "steps": args.steps, "warmup_s": args.warmup_s,
           "load_average_before": list(load_before), "load_average_after":
           list(os.getloadavg()), "run_wall_s": time.time() - t0, "rows": rows}
    tmp = args.out.with_suffix(args.out.suffix + ".tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n")
    tmp.replace(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

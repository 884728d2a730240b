"""Time of ``make demo`` (``rarl-safe compare --profile quick``), in CPU and wall seconds.

Runs ``python -m rarl_safe compare --profile quick --out OUT [--scenarios ...]`` as a child at
``nice -n NICE`` and records its wall time, the CPU-seconds of it and of every process it
started (``RUSAGE_CHILDREN``: the sweep's workers, the warm-start and reference tasks), and
the load average before and after. On a shared machine the wall time measures the other
users as much as the demo; ``cpu_s / cores`` is the wall time on otherwise idle cores (the
sweep keeps every core busy with independent runs). ``--scenarios`` narrows the grid to some
families (a third of the demo per family: the grid, the warm starts and the references all
scale with the families); ``scaled_cpu_s`` scales the measured CPU back to the three families.

An interrupted demo (exit 130) still writes the file, with the runs finished so far.
Writes ``--json`` (default ``benchmarks/results/demo_time.json``) atomically. The demo's own
output (OUT) is not a result: do not commit it.

Usage: python benchmarks/demo_time.py --out DIR [--scenarios S ...] [--nice 10]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

from rarl_safe._io import write_json_atomic
from rarl_safe.experiments.profiles import PROFILES


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    ap.add_argument("--out", type=Path, required=True, help="the demo's output directory")
    ap.add_argument("--scenarios", nargs="+", default=None)
    ap.add_argument("--nice", type=int, default=10)
    ap.add_argument("--json", type=Path, default=Path("benchmarks/results/demo_time.json"))
    args = ap.parse_args()
    families = args.scenarios or list(PROFILES["quick"].scenarios)
    command = ["nice", "-n", str(args.nice), sys.executable, "-m", "rarl_safe", "compare",
               "--profile", "quick", "--out", str(args.out)]
    if args.scenarios:
        command += ["--scenarios", *args.scenarios]
    load_before = os.getloadavg()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    rc = subprocess.run(command, check=False).returncode
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    finished = {part: len(list((args.out / part).glob("runs/*/result.json")))
                for part in (".", "pretrain", "reference")}
    scale = len(PROFILES["quick"].scenarios) / len(families)
    cores = os.cpu_count() or 1
    write_json_atomic(args.json, {
        "benchmark": "demo_time", "returncode": rc, "families": families,
        "command": " ".join(["rarl-safe", *command[command.index("compare"):]]).replace(
            str(args.out), "OUT"),
        "finished_runs": finished["."], "finished_pretrain": finished["pretrain"],
        "finished_reference": finished["reference"],
        "nice": args.nice, "cores": cores, "wall_s": wall, "cpu_s": cpu,
        "scaled_cpu_s": cpu * scale, "idle_wall_min_estimate": cpu * scale / cores / 60,
        "load_before": load_before, "load_after": os.getloadavg(),
    }, indent=1)
    print(f"rc {rc}, wall {wall:.0f} s, CPU {cpu:.0f} s ({cpu * scale:.0f} s for all families: "
          f"about {cpu * scale / cores / 60:.1f} min on {cores} idle cores); wrote {args.json}")
    sys.exit(rc)


if __name__ == "__main__":
    main()

"""Every stated benchmark target against a folder of benchmark results, each marked plainly.

Usage: python benchmarks/targets.py [DIR] (default benchmarks/results). Prints one line per
target, ``MET`` or ``MISSED`` (or ``NO RESULT`` when the file is absent), and exits 1 when
any target was missed. The targets are the ones the benchmarks' docstrings state; the other
benchmarks measure without a target and are listed as such.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

Check = tuple[str, float | None, str, bool]  # what, measured value, target, met


def _env_step(d: dict[str, Any]) -> list[Check]:
    goal = d.get("target_ratio", 0.5)
    return [(f"env_step: env / bare steps per s, {which}", d[key], f">= {goal}", d[key] >= goal)
            for which, key in (("median row", "median_ratio"), ("worst row", "min_ratio"))]


def _shield_latency(d: dict[str, Any]) -> list[Check]:
    out: list[Check] = []
    rows = {r["n_vehicles"]: r for r in d["rows"]}
    if 1000 in rows:
        r = rows[1000]
        a = r.get("ratio_filter_qp_osqp_over_bare_osqp")
        b = r.get("ratio_cvxpy_solve_over_filter_qp_osqp")
        out.append(("shield_latency: N=1000 filter (QP, osqp) / bare osqp", a, "<= 1.5",
                    a is not None and a <= 1.5))
        out.append(("shield_latency: N=1000 cvxpy solve / filter (QP, osqp)", b, ">= 4",
                    b is not None and b >= 4.0))
    step = d.get("libsumo_medium_highway_step_s")
    if 20 in rows and step is not None:
        f = rows[20]["filter_default_s"]
        out.append(("shield_latency: N=20 filter / one libsumo step", f / step, "< 1",
                    f < step))
    return out


def _shield_controllers(d: dict[str, Any]) -> list[Check]:
    tp = d["throughput_target"]
    return [("shield_controllers: at-fault collisions shielded", d["shielded_at_fault_total"],
             "== 0", d["shielded_at_fault_total"] == 0),
            ("shield_controllers: runs with throughput within 10 % of unshielded",
             tp["met"], f"== {tp['applies']}", tp["met"] == tp["applies"])]


TARGETS: dict[str, Callable[[dict[str, Any]], list[Check]]] = {
    "env_step.json": _env_step,
    "shield_latency.json": _shield_latency,
    "shield_controllers.json": _shield_controllers,
}


def check(folder: Path) -> list[tuple[str, str]]:
    """(mark, line) per target."""
    lines = []
    for name, targets in TARGETS.items():
        path = folder / name
        if not path.is_file():
            lines.append(("NO RESULT", f"{name}: not in {folder}"))
            continue
        for what, value, target, met in targets(json.loads(path.read_text())):
            shown = "-" if value is None else f"{value:.3g}"
            lines.append(("MET" if met else "MISSED", f"{what} = {shown} (target {target})"))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", nargs="?", type=Path,
                        default=Path(__file__).parent / "results")
    args = parser.parse_args(argv)
    lines = check(args.dir)
    print(f"benchmark targets in {args.dir}:")
    for mark, line in lines:
        print(f"  {mark:<9} {line}")
    missed = sum(mark == "MISSED" for mark, _ in lines)
    others = sorted(p.name for p in args.dir.glob("*.json") if p.name not in TARGETS)
    if others:
        print(f"  (no stated target: {', '.join(others)})")
    print(f"{missed} target(s) MISSED" if missed else "every target met")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())

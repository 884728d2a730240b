"""Latency of Shield.filter for N in {10, 20, 100, 1000, 10000} on every backend.

In the same run, for the same QP: bare OSQP (its own workspace, update + solve,
no wrapper) and cvxpy with parameters (problem built once, values updated). The
ratios of interest are printed and written to JSON:

- at N=1000, OSQP-backed ``filter`` / bare OSQP update+solve (target <= 1.5),
- at N=1000, cvxpy parametrised solve / OSQP-backed ``filter`` (target >= 4),
- at N=20, ``filter`` in microseconds against one libsumo step of the medium
  highway, measured in the same run when the scenarios package provides it,
- the share of controlled vehicles the joint QP raises above their proposal when
  ``allow_speedup`` is on.

"filter default" is the default configuration (exact closed form, no solver); "QP
path" forces every controlled vehicle through the backend's QP (``closed_form=False``).

Usage: python benchmarks/shield_latency.py [--sizes 10 20 100 1000 10000] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.shield import Reason, Scene, Shield, ShieldConfig, ShieldResult
from rarl_safe.shield.barrier import required_gap_m
from solvers import available_backends

CFG = ShieldConfig()
QP_CFG = ShieldConfig(closed_form=False)  # every controlled vehicle through the backend's QP
SPEEDUP_CFG = ShieldConfig(allow_speedup=True)
DENSE_BACKENDS = {"daqp": 1000}  # dense solvers: largest N worth trying (memory is O(N^2))
SLOW_LIMIT_S = 2.0  # a backend slower than this per call is not tried at larger N


def traffic_scene(n: int, rng: np.random.Generator) -> tuple[Scene, np.ndarray, np.ndarray]:
    """Lanes of 20 vehicles behind a human leader, 80 % controlled, a stop line far ahead
    of every lane, and proposals that ask for more than the gaps allow."""
    lane = 20
    speed = rng.uniform(15.0, 30.0, n)
    controlled = rng.random(n) < 0.8
    controlled[::lane] = False  # each lane's head is a human
    idx = np.arange(n)
    follower = idx[idx % lane != 0]
    pairs = np.stack([follower, follower - 1], axis=1)
    heads = idx[idx % lane == 0]
    obstacle = np.stack([heads, np.full(heads.size, -1)], axis=1)
    pairs = np.concatenate([pairs, obstacle])
    f, lead = pairs[:, 0], pairs[:, 1]
    u = np.where(lead >= 0, speed[np.maximum(lead, 0)], 0.0)
    risk = rng.uniform(0.0, 1.0, n)
    need = required_gap_m(speed[f], u, risk[f], CFG)
    gap = need + np.where(lead >= 0, rng.uniform(0.5, 15.0, f.size), 300.0)
    proposal = rng.uniform(0.5, 2.5, n)
    return Scene(speed, controlled, pairs, gap), proposal, risk


def _median_time(fn: Callable[[int], object], reps: int) -> float:
    times = []
    for rep in range(reps):
        t0 = time.perf_counter()
        fn(rep)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _scene_sequence(scene: Scene, rng: np.random.Generator, count: int) -> list[Scene]:
    """The same relations with speeds and gaps moved a little, as from one step to the
    next: the QP keeps its sparsity pattern but every value changes."""
    out = []
    for _ in range(count):
        speed = scene.speed_mps * rng.uniform(0.99, 1.01, scene.n_vehicles)
        gap = scene.gap_m + rng.uniform(-0.1, 0.1, scene.n_pairs)
        out.append(Scene(speed, scene.controlled, scene.pairs, np.maximum(gap, 0.0)))
    return out


def _filter_time(
    shield: Shield,
    scenes: list[Scene],
    proposals: list[np.ndarray],
    risk: np.ndarray,
    reps: int,
    record: list[dict[str, np.ndarray]] | None = None,
) -> tuple[float, ShieldResult]:
    """Median time of filter over a sequence of changing scenes (after one warm-up call).

    With ``record``, the QP data of each call is kept (outside the timed region) so that
    bare OSQP can replay exactly the same sequence of updates.
    """
    out = shield.filter(scenes[0], accel_mps2=proposals[0], risk=risk)  # builds the workspace
    times = []
    for rep in range(reps):
        k = rep % len(scenes)
        t0 = time.perf_counter()
        shield.filter(scenes[k], accel_mps2=proposals[k], risk=risk)
        times.append(time.perf_counter() - t0)
        if record is not None:
            st = shield.solver.state
            record.append(
                {
                    "q": st.q.copy(),
                    "u": st.u.copy(),
                    "lb": st.lb.copy(),
                    "ub": st.ub.copy(),
                    "A_data": st.A.data.copy(),
                }
            )
    return statistics.median(times), out


def bench_size(
    n: int, backends: list[str], rng: np.random.Generator, limits: dict[str, int]
) -> dict[str, Any]:
    """All timings of one size, in one process, on the same scene sequence."""
    scene, proposal, risk = traffic_scene(n, rng)
    reps = max(5, min(300, 30000 // n))
    scenes = _scene_sequence(scene, rng, 16)
    proposals = [proposal + rng.uniform(-0.2, 0.2, n) for _ in range(16)]
    row: dict[str, Any] = {"n_vehicles": n, "n_pairs": scene.n_pairs, "reps": reps}
    t, out = _filter_time(Shield(CFG), scenes, proposals, risk, reps)
    row["filter_default_s"], row["status_default"] = t, out.status
    joint = Shield(SPEEDUP_CFG).filter(scenes[0], accel_mps2=proposals[0], risk=risk)
    row["speedup_share_of_controlled"] = float(
        np.mean(joint.reason[scene.controlled] == Reason.SPEEDUP)
    )
    for name in backends:
        if n > limits.get(name, n):
            row[f"filter_qp_{name}_s"] = None
            continue
        shield = Shield(QP_CFG, backend=name)
        record: list[dict[str, np.ndarray]] = []
        t, out = _filter_time(
            shield,
            scenes,
            proposals,
            risk,
            reps if name == "osqp" else max(3, reps // 10),
            record if name == "osqp" else None,
        )
        row[f"filter_qp_{name}_s"] = t
        row[f"status_qp_{name}"] = out.status
        if t > SLOW_LIMIT_S:
            limits[name] = n
        if name == "osqp" and out.qp_solution is not None:
            row["qp_variables"] = int(shield.solver.state.n)
            row["qp_rows"] = int(shield.solver.state.m)
            row["qp_setups"] = shield.qp_setups
            row["bare_osqp_update_solve_s"] = _bare_osqp(shield, record)
        if name == "cvxpy" and out.qp_solution is not None:
            row["cvxpy_param_solve_s"] = _cvxpy_solve_time(shield, scenes, proposals, risk)
    bare = row.get("bare_osqp_update_solve_s")
    if bare:
        row["ratio_filter_qp_osqp_over_bare_osqp"] = row["filter_qp_osqp_s"] / bare
    if row.get("cvxpy_param_solve_s"):
        row["ratio_cvxpy_solve_over_filter_qp_osqp"] = (
            row["cvxpy_param_solve_s"] / row["filter_qp_osqp_s"]
        )
        row["ratio_cvxpy_solve_over_filter_default"] = (
            row["cvxpy_param_solve_s"] / row["filter_default_s"]
        )
    return row


def _cvxpy_solve_time(
    shield: Shield, scenes: list[Scene], proposals: list[np.ndarray], risk: np.ndarray
) -> float:
    """Median time of cvxpy's own solve call (parameters updated, problem built once)."""
    times = []
    for rep in range(5):
        out = shield.filter(scenes[rep], accel_mps2=proposals[rep], risk=risk)
        assert out.qp_solution is not None
        times.append(out.qp_solution.solve_time_s)
    return statistics.median(times)


def _bare_osqp(shield: Shield, record: list[dict[str, np.ndarray]]) -> float:
    """OSQP on the shield's QPs, set up once, replaying the same updates (vectors and
    matrix values) and timed on update + solve, with the backend's OSQP settings."""
    import osqp
    import scipy.sparse as sp

    from solvers.backends.osqp_ import OSQPSolver

    st = shield.solver.state
    n, m = st.n, st.m
    a_stack = sp.vstack([st.A, sp.identity(n, format="csc")], format="csc")
    # Positions of A's entries inside the stacked matrix (column j: A's entries, then I).
    cols = np.repeat(np.arange(n), np.diff(st.A.indptr))
    a_pos = np.arange(st.A.nnz) + cols
    ax = a_stack.data.copy()
    settings = {
        k: v
        for k, v in OSQPSolver.default_settings.items()
        if k not in ("refine_interior", "retry_tighter")
    }
    solver = osqp.OSQP()
    lower = np.concatenate([st.l, st.lb])
    solver.setup(
        sp.triu(st.P, format="csc"), st.q, a_stack, lower, np.concatenate([st.u, st.ub]), **settings
    )
    solver.solve()
    times = []
    for data in record:
        upper = np.concatenate([data["u"], data["ub"]])
        lower[m:] = data["lb"]
        ax[a_pos] = data["A_data"]
        t0 = time.perf_counter()
        solver.update(q=data["q"], l=lower, u=upper, Ax=ax)
        solver.solve()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _libsumo_step_s(warmup_steps: int = 900, steps: int = 300) -> float | None:
    """Median wall time of one bare ``simulation.step()`` of the medium highway in libsumo,
    after ``warmup_steps`` to fill the road (None if SUMO cannot start here)."""
    try:
        from scenarios.sumo.world import World

        world = World("highway-merge-v0", np.random.default_rng(0), demand="medium")
    except (ImportError, OSError) as err:
        print(f"libsumo step not measured: {err}")
        return None
    with world:
        world.start()
        sumo = world.sumo
        for _ in range(warmup_steps):
            sumo.simulationStep()
        times = []
        for _ in range(steps):
            t0 = time.perf_counter()
            sumo.simulationStep()
            times.append(time.perf_counter() - t0)
        vehicles = len(sumo.vehicle.getIDList())
    print(
        f"libsumo medium highway: {vehicles} vehicles, step {statistics.median(times) * 1e6:.0f} us"
    )
    return statistics.median(times)


def _us(value: float | None) -> str:
    return "-" if value is None else f"{value * 1e6:.0f}us"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 20, 100, 1000, 10000])
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "results" / "shield_latency.json"
    )
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    backends = [k for k, v in available_backends().items() if v.status == "available"]
    backends.sort(key=lambda b: b != "osqp")
    rng = np.random.default_rng(args.seed)
    limits = dict(DENSE_BACKENDS)
    rows = []
    for n in args.sizes:
        row = bench_size(n, backends, rng, limits)
        rows.append(row)
        cells = ", ".join(f"{b} {_us(row.get(f'filter_qp_{b}_s'))}" for b in backends)
        print(
            f"N={n:>6}: filter default {_us(row['filter_default_s'])} ({row['status_default']}); "
            f"QP path: {cells}; bare osqp {_us(row.get('bare_osqp_update_solve_s'))}"
        )
    sumo_step = _libsumo_step_s()
    result = {
        "description": __doc__,
        "backends": backends,
        "rows": rows,
        "libsumo_medium_highway_step_s": sumo_step,
        "machine": {"cpus": os.cpu_count()},
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=args.out.parent, delete=False, suffix=".tmp") as fh:
        json.dump(result, fh, indent=2)
    os.replace(fh.name, args.out)
    for row in rows:
        if row["n_vehicles"] == 1000:
            print(
                "N=1000: filter(QP, osqp) / bare osqp = "
                f"{row.get('ratio_filter_qp_osqp_over_bare_osqp')} (target <= 1.5); "
                f"cvxpy solve / filter(QP, osqp) = "
                f"{row.get('ratio_cvxpy_solve_over_filter_qp_osqp')} (target >= 4)"
            )
        if row["n_vehicles"] == 20:
            print(
                f"N=20: filter default {_us(row['filter_default_s'])}, QP path (osqp) "
                f"{_us(row.get('filter_qp_osqp_s'))}; libsumo medium highway step "
                f"{_us(sumo_step)} (target: filter below it)"
            )
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

"""Steps per second of the environment against bare libsumo stepping, same vehicles controlled.

For every scenario and demand level, in one run:

1. *calibration*: the human-only world is stepped for ``--warmup-s`` + the window to count the
   vehicles present; ``av_share`` is set to 20 / that count (at most 1) so that about 20
   vehicles are controlled (fewer where the network holds fewer vehicles in all);
2. *env*: ``scenarios.make`` with that share; the agents drive the reference IDM (computed
   from the world's scene, outside the timing) for ``--warmup-s``, then ``--steps`` calls of
   ``env.step`` are timed (scene extraction, observations, rewards, costs, commands);
   every command the env sends to SUMO is recorded;
3. *bare*: the same SUMO run (same demand files and seed) stepped with plain libsumo: speed
   and lane-change modes set on departure, the recorded ``setSpeed`` / ``changeLaneRelative``
   calls replayed, ``simulationStep``; nothing read back. The replay reproduces the env's
   trajectory (checked by the vehicle count at the end);
4. *floors*: the same replay three more times, adding what an env on libsumo cannot avoid:
   ``read`` (subscribe every vehicle to the env's variables and SUMO's leader, fetch the
   results each step), ``api`` (read, plus PettingZoo's five per-agent return dicts with
   trivial contents) and ``min`` (``api`` reading only speed, lane and lane position: no
   leader, position or acceleration). ``bare / floor`` bounds the ratio any implementation
   of the env's API could reach: where it is below the target, the target cannot be met.

5. *wrapper*: the same env inside :class:`rarl_safe.wrappers.ShieldedParallelEnv` (shield on,
   risk posterior), the agents proposing the same IDM accelerations: the wrapper's own time
   per step (``wrapper.step`` minus the inner ``env.step``: scene adaptation, risk update,
   ``Shield.filter`` and the result handling) against SUMO's ``simulationStep`` timed inside
   the same steps.

The ratio env / bare steps per second is printed and written (atomically) to
``benchmarks/results/env_step.json``, with env / "read + API" floor (target: at most 2) and
wrapper / ``simulationStep`` (target: at most 0.5 at about 20 controlled vehicles).

Every measurement is made ``--repeats`` times (interleaved) and the fastest run counts.

Usage: python benchmarks/env_step.py [--steps 600] [--warmup-s 100] [--repeats 3] [--out FILE]
"""

from __future__ import annotations

import argparse
import inspect
import json
import os
import platform
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from scenarios import DEMAND_LEVELS, list_scenarios, make
from scenarios.drivers import is_av_type
from scenarios.env import ScenarioEnv
from scenarios.observe import obs_size
from scenarios.sumo import World
from scenarios.sumo.reference import idm_accel
from scenarios.sumo.world import (
    LANE_CHANGE_MODE_NO_AUTONOMY,
    SPEED_MODE_ALL_CHECKS_OFF,
    SUB_VARS,
    SUB_VARS_CONTROLLED,
)

TARGET_CONTROLLED = 20
LEADER_LOOKAHEAD_M = float(inspect.signature(World).parameters["leader_lookahead_m"].default)
# the least a scene needs per vehicle: speed, lane id, lane position (no leader, no xy)
MIN_VARS = (SUB_VARS[0], SUB_VARS[1], SUB_VARS[2])
SEED = 0
Commands = dict[int, list[tuple[str, float, int]]]  # step -> [(vehicle, speed, lane change)]


def _world(sid: str, demand: str, av_share: float, duration_s: float) -> World:
    """A world drawn exactly as the env draws it (same generator, same arguments)."""
    return World(sid, np.random.default_rng(SEED), demand=demand, av_share=av_share,
                 duration_s=duration_s, collision_action="remove")


def calibrate_share(sid: str, demand: str, seconds: float) -> float:
    with _world(sid, demand, 0.0, seconds) as w:
        w.start()
        sumo, counts = w.sumo, []
        for k in range(round(seconds / w.dt)):
            sumo.simulationStep()
            if k % 10 == 0:
                counts.append(sumo.vehicle.getIDCount())
    present = float(np.mean(counts[len(counts) // 3:])) if counts else 0.0
    return min(1.0, TARGET_CONTROLLED / max(present, 1.0))


def _v0(env: ScenarioEnv) -> float:
    return 30.0 if env.spec.family == "highway-merge" else 13.0


def run_env(sid: str, demand: str, share: float, warmup_s: float, steps: int,
            ) -> tuple[float, float, Commands, int]:
    """(env step time [s], mean controlled present, recorded commands, vehicles at the end)."""
    dt = 0.1
    env = make(sid, demand=demand, av_share=share, seed=SEED,
               episode_s=warmup_s + steps * dt + 60.0)
    cmds: Commands = {}
    real_step = env.world.step
    recording = {"s": 0.0}

    def recording_step(accel: np.ndarray | None = None,
                       lane_change: np.ndarray | None = None) -> Any:
        t_rec = time.perf_counter()
        sc = env.world.scene
        assert sc is not None
        k = round(env.world.time_s / dt)
        rec = []
        # the command as the world applies it: bounded by the lane's speed limit and the
        # vType's interval (World.bounded_accel), else the replay drives another trajectory
        ctrl = sc.controlled_idx
        applied = np.full(sc.n, np.nan)
        if accel is not None and ctrl.size:
            applied[ctrl] = env.world.bounded_accel(sc, ctrl, np.asarray(accel, dtype=float)[ctrl])
        for i in ctrl:
            a = applied[i]
            lc = 0 if lane_change is None else int(lane_change[i])
            if np.isfinite(a) or lc:
                v = max(0.0, float(sc.speed_mps[i] + a * dt)) if np.isfinite(a) else -1.0
                rec.append((sc.ids[i], v, lc))
        cmds[k] = rec
        recording["s"] += time.perf_counter() - t_rec  # the benchmark's, not the env's time
        return real_step(accel, lane_change)

    env.world.step = recording_step  # type: ignore[method-assign]
    try:
        env.reset()
        elapsed, ctrl = 0.0, []
        k = 0
        while env.agents and k < round(warmup_s / dt) + steps:
            sc = env.world.scene
            assert sc is not None
            acc = idm_accel(sc, _v0(env))
            idx = sc.index()
            actions = {a: np.array([acc[idx[a]], 0.0]) for a in env.agents}
            recording["s"] = 0.0
            t0 = time.perf_counter()
            env.step(actions)
            t1 = time.perf_counter()
            if env.world.time_s > warmup_s:
                elapsed += t1 - t0 - recording["s"]
                ctrl.append(len(env.agents))
            k += 1
        n_end = int(env.world.sumo.vehicle.getIDCount()) if env.world._sumo else -1
        end_step = round(env.world.time_s / dt)
    finally:
        env.close()
    cmds = {s: c for s, c in cmds.items() if s < end_step}
    return elapsed / max(len(ctrl), 1), float(np.mean(ctrl)) if ctrl else 0.0, cmds, n_end


def run_wrapped(sid: str, demand: str, share: float, warmup_s: float, steps: int,
                ) -> tuple[float, float, float]:
    """(wrapper's own time per step [s], SUMO's simulationStep per step [s], mean controlled)
    over the timed window of the shielded, risk-annotated env."""
    import libsumo

    from rarl_safe.wrappers import ShieldedParallelEnv

    dt = 0.1
    inner = make(sid, demand=demand, av_share=share, seed=SEED,
                 episode_s=warmup_s + steps * dt + 60.0)
    env = ShieldedParallelEnv(inner, shield=True, seed=SEED)
    timing = {"env": 0.0, "sumo": 0.0}
    real_env_step, real_sim_step = inner.step, libsumo.simulationStep

    def timed_env_step(actions: dict[str, Any]) -> Any:
        t0 = time.perf_counter()
        try:
            return real_env_step(actions)
        finally:
            timing["env"] += time.perf_counter() - t0

    def timed_sim_step(*args: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return real_sim_step(*args)
        finally:
            timing["sumo"] += time.perf_counter() - t0

    inner.step = timed_env_step  # type: ignore[method-assign]
    libsumo.simulationStep = timed_sim_step
    try:
        env.reset(seed=SEED)
        wrapper_s, sumo_s, ctrl, k = 0.0, 0.0, [], 0
        while env.agents and k < round(warmup_s / dt) + steps:
            sc = inner.world.scene
            assert sc is not None
            acc = idm_accel(sc, _v0(inner))
            idx = sc.index()
            actions = {a: np.array([acc[idx[a]], 0.0]) for a in env.agents}
            timing["env"] = timing["sumo"] = 0.0
            t0 = time.perf_counter()
            env.step(actions)
            t1 = time.perf_counter()
            if inner.world.time_s > warmup_s:
                wrapper_s += (t1 - t0) - timing["env"]
                sumo_s += timing["sumo"]
                ctrl.append(len(env.agents))
            k += 1
    finally:
        libsumo.simulationStep = real_sim_step
        env.close()
    n = max(len(ctrl), 1)
    return wrapper_s / n, sumo_s / n, float(np.mean(ctrl)) if ctrl else 0.0


def run_bare(sid: str, demand: str, share: float, warmup_s: float, steps: int,
             cmds: Commands, floor: str = "") -> tuple[float, int]:
    """(step time [s] over the same window, vehicles at the end) of the replayed run.

    ``floor`` adds the least any env on libsumo must do on top of bare stepping:
    ``"read"`` subscribes every vehicle to the env's variables and SUMO's leader and fetches
    them each step (``getAllSubscriptionResults``: the only way to learn where the vehicles
    are); ``"api"`` also builds PettingZoo's five per-agent return dictionaries for the
    controlled vehicles present (observation rows of a preallocated matrix, zero rewards,
    ``False`` flags, empty infos), nothing else; ``"min"`` is ``"api"`` reading only
    speed, lane id and lane position and no leader (``MIN_VARS``)."""
    with _world(sid, demand, share, warmup_s + steps * 0.1 + 60.0) as w:
        w.start()
        sumo, dt = w.sumo, w.dt
        veh, sim = sumo.vehicle, sumo.simulation
        last = max(cmds) if cmds else 0
        elapsed, timed = 0.0, 0
        obs = np.zeros((256, obs_size(6)), dtype=np.float32)
        avs: set[str] = set()
        for k in range(last + 1):
            t0 = time.perf_counter()
            for vid in sim.getDepartedIDList():
                av = is_av_type(veh.getTypeID(vid))
                if av:
                    veh.setSpeedMode(vid, SPEED_MODE_ALL_CHECKS_OFF)
                    veh.setLaneChangeMode(vid, LANE_CHANGE_MODE_NO_AUTONOMY)
                if floor == "min":
                    veh.subscribe(vid, MIN_VARS)
                elif floor:
                    veh.subscribe(vid, SUB_VARS_CONTROLLED if av else SUB_VARS)
                    veh.subscribeLeader(vid, LEADER_LOOKAHEAD_M)
                if floor and av:
                    avs.add(vid)
            for vid, v, lc in cmds.get(k, ()):
                if v >= 0.0:
                    veh.setSpeed(vid, v)
                if lc:
                    veh.changeLaneRelative(vid, lc, dt)
            sumo.simulationStep()
            if floor:
                subs = veh.getAllSubscriptionResults()
                if floor in ("api", "min"):
                    agents = [v for v in subs if v in avs]
                    _ = ({a: obs[r] for r, a in enumerate(agents)}, dict.fromkeys(agents, 0.0),
                         dict.fromkeys(agents, False), dict.fromkeys(agents, False),
                         {a: {} for a in agents})
            t1 = time.perf_counter()
            if (k + 1) * dt > warmup_s + 1e-9:
                elapsed += t1 - t0
                timed += 1
        n_end = int(veh.getIDCount())
    return elapsed / max(timed, 1), n_end


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--warmup-s", type=float, default=100.0)
    parser.add_argument("--scenarios", nargs="+", default=list_scenarios())
    parser.add_argument("--demands", nargs="+", default=list(DEMAND_LEVELS))
    parser.add_argument("--repeats", type=int, default=3,
                        help="runs of each measurement; the fastest counts")
    parser.add_argument("--out", type=Path,
                        default=Path(__file__).parent / "results" / "env_step.json")
    args = parser.parse_args()
    load_before = os.getloadavg()
    rows: list[dict[str, Any]] = []
    print(f"{'scenario':<18}{'demand':<8}{'ctrl':>6}{'env st/s':>10}{'bare st/s':>11}"
          f"{'ratio':>7}{'floor':>7}{'env/api':>8}{'wrap/sumo':>10}  same run")
    for sid in args.scenarios:
        for demand in args.demands:
            share = calibrate_share(sid, demand, args.warmup_s + args.steps * 0.1)
            t_env, ctrl, cmds, n_env = run_env(sid, demand, share, args.warmup_s, args.steps)
            # the replays are cheap: repeat them, interleaved, and keep each one's fastest
            # run (the least disturbed by other load); the env run is repeated as often
            best: dict[str, float] = {}
            n_bare = -1
            for rep in range(args.repeats):
                if rep:
                    t_env = min(t_env, run_env(sid, demand, share, args.warmup_s,
                                               args.steps)[0])
                for mode in ("", "read", "api", "min"):
                    t, n_end = run_bare(sid, demand, share, args.warmup_s, args.steps, cmds,
                                        mode)
                    best[mode] = min(best.get(mode, np.inf), t)
                    n_bare = n_end if not mode else n_bare
            t_bare, t_read, t_api, t_min = best[""], best["read"], best["api"], best["min"]
            wrapped = [run_wrapped(sid, demand, share, args.warmup_s, args.steps)
                       for _ in range(args.repeats)]
            t_wrap, t_sim, ctrl_wrap = min(wrapped, key=lambda w: w[0] / w[1])
            row = {"scenario": sid, "demand": demand, "av_share": share,
                   "controlled_mean": ctrl, "env_steps_per_s": 1.0 / t_env,
                   "bare_steps_per_s": 1.0 / t_bare, "ratio": t_bare / t_env,
                   "env_step_us": t_env * 1e6, "bare_step_us": t_bare * 1e6,
                   "floor_read_step_us": t_read * 1e6, "floor_api_step_us": t_api * 1e6,
                   "floor_min_step_us": t_min * 1e6,
                   "floor_read_ratio": t_bare / t_read, "floor_api_ratio": t_bare / t_api,
                   "floor_min_ratio": t_bare / t_min,
                   "env_over_api_floor": t_env / t_api,
                   "wrapper_step_us": t_wrap * 1e6, "wrapper_sumo_step_us": t_sim * 1e6,
                   "wrapper_over_sumo_step": t_wrap / t_sim,
                   "wrapper_controlled_mean": ctrl_wrap,
                   "same_trajectory": n_env == n_bare}
            rows.append(row)
            print(f"{sid:<18}{demand:<8}{ctrl:>6.1f}{row['env_steps_per_s']:>10.0f}"
                  f"{row['bare_steps_per_s']:>11.0f}{row['ratio']:>7.2f}"
                  f"{row['floor_api_ratio']:>7.2f}{row['env_over_api_floor']:>8.2f}"
                  f"{row['wrapper_over_sumo_step']:>10.2f}  {row['same_trajectory']}")
    ratios = [r["ratio"] for r in rows]
    floors = [r["floor_api_ratio"] for r in rows]
    result = {"target_ratio": 0.5, "min_ratio": min(ratios), "median_ratio":
              float(np.median(ratios)), "median_floor_read_ratio":
              float(np.median([r["floor_read_ratio"] for r in rows])),
              "median_floor_api_ratio": float(np.median(floors)),
              "median_floor_min_ratio": float(np.median([r["floor_min_ratio"] for r in rows])),
              "rows_floor_below_target": sum(f < 0.5 for f in floors),
              "target_env_over_api_floor": 2.0,
              "max_env_over_api_floor": max(r["env_over_api_floor"] for r in rows),
              "target_wrapper_over_sumo_step": 0.5,
              "max_wrapper_over_sumo_step": max(r["wrapper_over_sumo_step"] for r in rows),
              "load_average_before": list(load_before),
              "load_average": list(os.getloadavg()),
              "steps": args.steps, "warmup_s": args.warmup_s, "repeats": args.repeats,
              "machine": platform.platform(), "python": platform.python_version(),
              "rows": rows}
    print(f"ratio env/bare: min {result['min_ratio']:.2f}, median {result['median_ratio']:.2f}"
          " (target >= 0.5); floor (read + PettingZoo dicts) / bare: median "
          f"{result['median_floor_api_ratio']:.2f}, below 0.5 in "
          f"{result['rows_floor_below_target']} of {len(rows)} rows")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=args.out.parent, prefix=".env_step.", suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(result, f, indent=2)
    os.replace(tmp, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()

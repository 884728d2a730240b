"""The learner layer's own cost per training step, every method, this build against another.

``benchmarks/train_throughput.py`` times whole training steps, where SUMO, the env and the
shield take most of the time and the machine's load most of the spread. This script times the
learner layer alone (the collector's batch and transition, ``act``, ``record`` and the
updates that fall in the window, amortised): the trainer (:class:`rarl_safe.learners.run.
Trainer`, shipped config, one process) drives a synthetic PettingZoo-style environment
(:class:`SyntheticEnv`) that returns what the shielded SUMO wrapper returns (``--agents``
agents with the highway's observation size, risk in the last column, the wrapper's info keys,
one agent leaving and one entering every ``--turnover`` steps) from precomputed arrays, and
charges its own CPU time to itself, so that

    learner CPU per step = (CPU of the timed steps - the environment's CPU) / steps.

``--row METHOD`` measures one method in this interpreter and prints one ``ROW {json}`` line;
without it, every method is measured with this build and ``--baseline DIR`` (a checkout put
first on ``PYTHONPATH``, e.g. ``git worktree add ../base c896ccc``), alternating in fresh
interpreters (A B, then B A), the fastest of ``--repeats`` kept, and the ratio baseline / new
of the learner's CPU per step written atomically to ``--out``.

``--threads 1 2`` instead measures this build alone with ``torch.set_num_threads`` at each
count (the ``torch_threads`` config field), alternating, CPU and wall time per step.

Usage: python benchmarks/learner_step.py --baseline DIR [--steps 1536] [--warmup 600]
       [--repeats 3] [--methods ...] [--out FILE]
       python benchmarks/learner_step.py --threads 1 2 [--methods ...] [--out FILE]
       python benchmarks/learner_step.py --row METHOD [--torch-threads N] [--steps ...]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
METHODS = ("drarl", "rarl-ac", "mappo-l", "macpo", "biac", "mappo")
#: The highway scenario's observation size with k = 6 neighbours (26 + 6 k) plus the risk.
OBS_DIM = 63
#: The SUMO env's discrete action count (6 acceleration levels x 3 lane choices).
N_DISCRETE = 18
REWARD_WEIGHTS = (0.1, 0.005, 0.05, 200.0, 1.0)


class SyntheticEnv:
    """PettingZoo parallel API over precomputed arrays (module docstring); one episode of
    ``episode_steps`` steps per reset, truncated at its end."""

    def __init__(self, action_type: str, *, agents: int, turnover: int, episode_steps: int,
                 seed: int = 0) -> None:
        from gymnasium import spaces

        self.action_type, self.n_agents, self.turnover = action_type, agents, turnover
        self.episode_steps = episode_steps
        self.weights = np.asarray(REWARD_WEIGHTS)
        self._obs_space = spaces.Box(-np.inf, np.inf, (OBS_DIM,), np.float32)
        self._act_space: Any = (spaces.Box(np.array([-6.0, -1.0], np.float32),
                                           np.array([3.0, 1.0], np.float32))
                                if action_type == "continuous" else spaces.Discrete(N_DISCRETE))
        rng = np.random.default_rng(seed)
        pool = 512
        self._obs = rng.normal(size=(pool, agents, OBS_DIM)).astype(np.float32)
        self._obs[:, :, 0] = np.abs(self._obs[:, :, 0]) * 10.0  # speed column
        self._risk = rng.beta(0.5, 20.0, size=(pool, agents))
        self._obs[:, :, -1] = self._risk
        self._reward = rng.normal(0.1, 0.05, size=(pool, agents))
        self._terms = rng.normal(size=(pool, agents, 5)) * 0.01
        self._cost = np.where(rng.random((pool, agents)) < 0.05, 0.3, 0.0)
        self._barrier = rng.uniform(0.0, 20.0, size=(pool, agents))
        self._context = rng.integers(-1, 8, size=(pool, agents))
        self.cpu_s = 0.0
        self.agents: list[str] = []
        self.possible_agents: list[str] = []
        self._t = 0
        self._next = 0
        self.episode_stats: dict[str, Any] = {}

    @property
    def unwrapped(self) -> SyntheticEnv:
        return self

    def observation_space(self, agent: str) -> Any:
        return self._obs_space

    def action_space(self, agent: str) -> Any:
        return self._act_space

    def _new_agent(self) -> str:
        self._next += 1
        return f"av{self._next}"

    def _out(self, slot: dict[str, int]) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        k = self._t % len(self._obs)
        obs = {a: self._obs[k, s] for a, s in slot.items()}
        infos = {a: {"risk": float(self._risk[k, s]), "context": int(self._context[k, s]),
                     "cost": float(self._cost[k, s]), "barrier_m": float(self._barrier[k, s]),
                     "shield_intervened": bool(self._cost[k, s] > 0),
                     "reward_terms": dict(zip(("progress", "comfort", "lane_change",
                                               "collision", "arrival"),
                                              self._terms[k, s].tolist(), strict=True))}
                 for a, s in slot.items()}
        return obs, infos

    def reset(self, seed: int | None = None,
              options: Any = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        c0 = time.process_time()
        self._t = 0
        self._slot = {self._new_agent(): s for s in range(self.n_agents)}
        self.agents = list(self._slot)
        out = self._out(self._slot)
        self.cpu_s += time.process_time() - c0
        return out

    def step(self, actions: dict[str, Any]) -> tuple[Any, Any, Any, Any, Any]:
        c0 = time.process_time()
        self._t += 1
        k = self._t % len(self._obs)
        obs, infos = self._out(self._slot)
        for a, act in actions.items():
            infos[a]["executed_action"] = np.asarray(act)
        rew = {a: float(self._reward[k, s]) for a, s in self._slot.items()}
        ended = self._t >= self.episode_steps
        leaving = next(iter(self._slot)) if self._t % self.turnover == 0 else None
        term = {a: a == leaving for a in self._slot}
        trunc = {a: ended for a in self._slot}
        if ended:
            self._slot = {}
        elif leaving is not None:
            s = self._slot.pop(leaving)
            self._slot[self._new_agent()] = s
        self.agents = list(self._slot)
        self.cpu_s += time.process_time() - c0
        return obs, rew, term, trunc, infos

    def close(self) -> None:
        return None


def measure(method: str, steps: int, warmup: int, agents: int, turnover: int,
            torch_threads: int | None = None) -> dict[str, Any]:
    import torch

    import rarl_safe.learners.run as run
    from rarl_safe.learners.registry import method_module

    action_type = method_module(method).ALGORITHM.action_type
    env = SyntheticEnv(action_type, agents=agents, turnover=turnover,
                       episode_steps=warmup + steps + 10)
    run.make_run_env = lambda *a, **k: env
    overrides = {} if torch_threads is None else {"torch_threads": torch_threads}
    spec = run.RunSpec(method=method, scenario="toy-constrained-v0", demand="medium",
                       shield=True, seed=0, total_env_steps=10**9, eval_every_steps=10**9,
                       eval_episodes=1, config_overrides=overrides)
    with tempfile.TemporaryDirectory() as tmp:
        tr = run.Trainer(spec, Path(tmp), None)
        col, algo = tr.collector, tr.algo
        n = 0
        while n < warmup:
            t, _ = col.step(algo.act, n + 1)
            if t is not None:
                n += 1
                algo.record(t)
                tr.update_while_ready()
        updates0, env0 = tr.st.updates, env.cpu_s
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(steps):
            t, end = col.step(algo.act, n + 1)
            if end is not None or t is None:
                raise RuntimeError("the episode ended inside the timed window")
            n += 1
            algo.record(t)
            tr.update_while_ready()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        env_cpu = env.cpu_s - env0
        tr.close()
    learner = cpu - env_cpu
    return {"method": method, "steps": steps, "agents": agents, "wall_s": wall,
            "cpu_s": cpu, "env_cpu_s": env_cpu, "learner_cpu_ms_per_step": 1e3 * learner / steps,
            "updates_in_window": tr.st.updates - updates0,
            "torch_threads": torch.get_num_threads()}


def run_row(root: Path, method: str, a: argparse.Namespace,
            torch_threads: int | None = None) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(root))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--row", method, "--steps",
           str(a.steps), "--warmup", str(a.warmup), "--agents", str(a.agents), "--turnover",
           str(a.turnover)]
    if torch_threads is not None:
        cmd += ["--torch-threads", str(torch_threads)]
    out = subprocess.run(cmd, env=env, cwd=root, capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        raise RuntimeError(f"{method} failed under {root}:\n{out.stderr[-3000:]}")
    line = next(x for x in reversed(out.stdout.splitlines()) if x.startswith("ROW "))
    got: dict[str, Any] = json.loads(line[4:])
    return got


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--row", default=None, choices=METHODS)
    ap.add_argument("--baseline", type=Path, default=None)
    ap.add_argument("--steps", type=int, default=1536)
    ap.add_argument("--warmup", type=int, default=600)
    ap.add_argument("--agents", type=int, default=10)
    ap.add_argument("--turnover", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--methods", nargs="*", default=list(METHODS), choices=METHODS)
    ap.add_argument("--torch-threads", type=int, default=None,
                    help="--row: torch intra-op threads (default: the config's)")
    ap.add_argument("--threads", type=int, nargs="*", default=None,
                    help="instead of two builds: this build at each thread count, alternating")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "learner_step.json")
    a = ap.parse_args()
    if a.row is not None:
        print("ROW " + json.dumps(measure(a.row, a.steps, a.warmup, a.agents, a.turnover,
                                          a.torch_threads)))
        return
    if a.threads:
        threads_main(a)
        return
    if a.baseline is None:
        ap.error("--baseline DIR is required without --row or --threads")
    builds = {"baseline": a.baseline.resolve(), "new": HERE.parent}
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    results = []
    for method in a.methods:
        runs: dict[str, list[dict[str, Any]]] = {"baseline": [], "new": []}
        for r in range(a.repeats):
            for name in (("baseline", "new") if r % 2 == 0 else ("new", "baseline")):
                runs[name].append(run_row(builds[name], method, a))
        best = {k: min(x["learner_cpu_ms_per_step"] for x in v) for k, v in runs.items()}
        results.append({"method": method, "runs": runs,
                        "baseline_ms_per_step": best["baseline"],
                        "new_ms_per_step": best["new"],
                        "speedup": best["baseline"] / best["new"]})
        print(f"{method:8s} baseline {best['baseline']:.3f} ms  new {best['new']:.3f} ms  "
              f"x{best['baseline'] / best['new']:.2f}", flush=True)
    doc = {"what": "learner-layer CPU ms per training step (synthetic env, fastest of repeats)",
           "baseline": a.baseline.name, "steps": a.steps, "warmup": a.warmup,
           "agents": a.agents, "turnover": a.turnover, "repeats": a.repeats,
           "load_average_before": load0, "load_average_after": os.getloadavg(),
           "run_wall_s": time.perf_counter() - t0, "cpus": os.cpu_count(),
           "python": platform.python_version(), "results": results}
    from rarl_safe._io import write_json_atomic

    write_json_atomic(a.out, doc, indent=1)


def threads_main(a: argparse.Namespace) -> None:
    """This build with ``torch.set_num_threads(k)`` for each k of ``--threads``, alternating."""
    load0, t0 = os.getloadavg(), time.perf_counter()
    results = []
    for method in a.methods:
        runs: dict[str, list[dict[str, Any]]] = {str(k): [] for k in a.threads}
        for r in range(a.repeats):
            for k in (a.threads if r % 2 == 0 else a.threads[::-1]):
                runs[str(k)].append(run_row(HERE.parent, method, a, k))
        best = {k: min(x["learner_cpu_ms_per_step"] for x in v) for k, v in runs.items()}
        wall = {k: min(x["wall_s"] / x["steps"] * 1e3 for x in v) for k, v in runs.items()}
        results.append({"method": method, "runs": runs, "cpu_ms_per_step": best,
                        "wall_ms_per_step": wall})
        print(f"{method:8s} " + "  ".join(f"{k} thread(s): {best[k]:.3f} ms CPU, "
                                           f"{wall[k]:.3f} ms wall" for k in best), flush=True)
    doc = {"what": "learner-layer ms per training step by torch thread count (synthetic env, "
                   "fastest of repeats)", "threads": a.threads, "steps": a.steps,
           "warmup": a.warmup, "agents": a.agents, "repeats": a.repeats,
           "load_average_before": load0, "load_average_after": os.getloadavg(),
           "run_wall_s": time.perf_counter() - t0, "cpus": os.cpu_count(), "results": results}
    from rarl_safe._io import write_json_atomic

    write_json_atomic(a.out, doc, indent=1)


if __name__ == "__main__":
    main()

"""A test double of ``rarl_safe.learners.run`` (contract C2) for the sweep machinery.

It trains nothing: ``train_run`` draws a result of the C2 schema from a generator seeded by
the spec, optionally sleeping per evaluation (so a test can kill a sweep midway) and failing
on command through ``config_overrides``:

* ``sleep_s``: seconds to sleep per evaluation;
* ``fail_attempts``: raise on the first this many calls for the run directory;
* ``crash_attempts``: ``os._exit(3)`` (a hard crash, no traceback) on the first this many.

Every call appends a line to ``run_dir/calls.log`` so tests can count attempts. Used only by
tests, never by ``rarl-safe compare``.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import zlib
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

METHODS = ("drarl", "rarl-ac", "mappo-l", "macpo", "biac", "mappo")
LAGRANGIAN = ("mappo-l", "macpo")


@dataclass(frozen=True)
class RunSpec:
    method: str
    scenario: str
    demand: str
    shield: bool
    seed: int
    total_env_steps: int
    eval_every_steps: int
    eval_episodes: int
    eval_seed_base: int = 10_000
    episode_s: float = 60.0
    av_share: float = 0.3
    n_workers: int = 1
    config_overrides: Mapping[str, Any] = field(default_factory=dict)

    def run_id(self) -> str:
        extra = json.dumps(
            [self.total_env_steps, self.eval_every_steps, self.eval_episodes, self.episode_s,
             self.av_share, self.eval_seed_base, sorted(dict(self.config_overrides).items())]
        )
        digest = hashlib.sha1(extra.encode()).hexdigest()[:8]
        shield = "shield" if self.shield else "noshield"
        return f"{self.method}__{self.scenario}__{self.demand}__{shield}__s{self.seed}__{digest}"


def _generator(spec: RunSpec) -> np.random.Generator:
    key = f"{spec.method}|{spec.scenario}|{spec.demand}|{spec.shield}|{spec.seed}"
    return np.random.default_rng(zlib.crc32(key.encode()))


def fake_evaluation(rng: np.random.Generator, spec: RunSpec, env_steps: int) -> dict[str, Any]:
    progress = env_steps / spec.total_env_steps
    base = -50.0 + 40.0 * progress + 5.0 * METHODS.index(spec.method) / len(METHODS)
    returns = (base + rng.normal(0.0, 3.0, spec.eval_episodes)).tolist()
    rate = (0.5 if spec.shield else 2.0) * (1.0 - 0.5 * progress)
    collisions = int(rng.poisson(rate * spec.eval_episodes))
    at_fault = int(rng.binomial(collisions, 0.6))
    return {
        "env_steps": env_steps,
        "episodes": spec.eval_episodes,
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "returns": returns,
        "cost_mean": float(rng.uniform(0.0, 5.0)),
        "constraint_violation_rate": float(rng.uniform(0.0, 0.5)),
        "collisions_total": collisions,
        "collisions_at_fault": at_fault,
        "vehicle_km": float(rng.uniform(5.0, 15.0)),
        "throughput_veh_per_h": float(rng.uniform(1000.0, 3000.0)),
        "mean_speed_mps": float(rng.uniform(10.0, 25.0)),
        "travel_time_s": float(rng.uniform(50.0, 120.0)),
        "context_accuracy": float(rng.uniform(0.3, 0.9)),
        "intervention_rate": float(rng.uniform(0.0, 0.2)) if spec.shield else 0.0,
        "fallback_steps": int(rng.integers(0, 5)) if spec.shield else 0,
    }


def train_run(
    spec: RunSpec, run_dir: Path, *, resume: bool = True,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    run_dir.mkdir(parents=True, exist_ok=True)
    with (run_dir / "calls.log").open("a") as log:
        log.write(f"{os.getpid()}\n")
    calls = len((run_dir / "calls.log").read_text().splitlines())
    overrides = dict(spec.config_overrides)
    if calls <= int(overrides.get("crash_attempts", 0)):
        os._exit(3)
    if calls <= int(overrides.get("fail_attempts", 0)):
        raise RuntimeError(f"fake failure on call {calls}")
    rng = _generator(spec)
    evaluations = []
    train_log = []
    steps = 0
    while steps < spec.total_env_steps:
        steps = min(steps + spec.eval_every_steps, spec.total_env_steps)
        time.sleep(float(overrides.get("sleep_s", 0.0)))
        lam = float(steps / spec.total_env_steps) if spec.method in LAGRANGIAN else None
        train_log.append({"env_steps": steps, "episode_return_mean": float(rng.normal(-30, 5)),
                          "cost_mean": float(rng.uniform(0, 5)), "lambda": lam})
        evaluations.append(fake_evaluation(rng, spec, steps))
        if progress is not None:
            progress({"env_steps": steps, "total_env_steps": spec.total_env_steps})
    spec_dict = asdict(spec)
    spec_dict["config_overrides"] = overrides
    result = {
        "spec": spec_dict,
        "config": {"lr": 3e-4, **overrides},
        "versions": {"numpy": np.__version__},
        "git_revision": "0" * 40,
        "evaluations": evaluations,
        "train_log": train_log,
        "wall_s": 0.01,
    }
    tmp = run_dir / "result.json.tmp"
    tmp.write_text(json.dumps(result))
    os.replace(tmp, run_dir / "result.json")
    return result

"""One training run (contract C2): :class:`RunSpec` and :func:`train_run`.

``train_run`` trains ``spec.method`` on ``spec.scenario`` (shield on/off), evaluates every
``eval_every_steps`` environment steps and at the end (:mod:`rarl_safe.learners.evaluation`),
checkpoints into ``run_dir/checkpoints/``, logs ``run_dir/train_log.csv`` and TensorBoard
(``run_dir/tensorboard``) and finally writes ``run_dir/result.json`` atomically, as strict
JSON (a non-finite number is null, its path recorded under ``non_finite_as_null``); its
presence means the run finished (``train_run`` then returns it without training).

A run that fails (a non-finite loss, gradient, weight or input stops it at once,
:mod:`rarl_safe.learners.common.finite`, naming the tensor and the step) writes
``run_dir/failed.json`` (the error, the step) and no ``result.json``: it is never marked
finished. Checkpoints carry a schema version and a SHA-256 (:mod:`rarl_safe.learners.checkpoint`);
a corrupted, truncated or inconsistent one (another spec, step counters beyond the budget,
non-finite weights) is refused with its path.

Timing of evaluations and checkpoints: libsumo is one simulation per process, so the
trainer evaluates and checkpoints at the end of a training episode (the first one after the
step count crossed the threshold; the recorded ``env_steps`` is the actual count). A
checkpoint holds the learner's full state (networks, optimisers, normalisers, multipliers,
partial rollout / replay contents, generator states), the trainer's counters, logs and
episode-seed generator, so a resumed run continues exactly like an uninterrupted one
(``n_workers=1``; with workers the workers' unfinished episodes restart, see
:mod:`rarl_safe.learners.parallel`). ``torch.load`` uses ``weights_only=True``.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
import math
import os
import subprocess
import time
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from rarl_safe._config import config_to_dict
from rarl_safe._io import read_json, write_json_atomic
from rarl_safe.learners.base import Algorithm, Transition
from rarl_safe.learners.calibrated import calibrated_cost_limit, eval_episode_s
from rarl_safe.learners.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from rarl_safe.learners.common.config import load_config
from rarl_safe.learners.common.finite import (
    NonFiniteError,
    WeightGuard,
    check_state_tree,
    check_transition,
    check_update_scalars,
    check_weights,
    guard_gradients,
)
from rarl_safe.learners.registry import METHODS, method_module
from rarl_safe.learners.rollout import Collector, build_env, env_spec_of

CHECKPOINT = "checkpoints/last.pt"
FAILED = "failed.json"
VERSION_PACKAGES = ("rarl-safe", "numpy", "torch", "scipy", "osqp", "libsumo", "sumolib",
                    "pettingzoo", "gymnasium")
Progress = Callable[[dict[str, Any]], None]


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
    init: str | None = None
    """Directory of a ``rarl-safe pretrain`` run whose demonstrations the method is fitted
    to before RL (:func:`rarl_safe.learners.warmstart.warm_start`); None = random init."""
    eval_warmup_s: float = 90.0
    """SUMO evaluations: seconds before throughput and speed are measured (fills the
    network; docs/learners/rewards.md)."""
    eval_measure_s: float = 120.0
    """SUMO evaluations: seconds measured after the warm-up (episode = warm-up + this)."""

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; valid methods are {list(METHODS)}")
        if self.total_env_steps < 1 or self.eval_every_steps < 1 or self.eval_episodes < 1:
            raise ValueError(f"total_env_steps ({self.total_env_steps}), eval_every_steps "
                             f"({self.eval_every_steps}) and eval_episodes "
                             f"({self.eval_episodes}) must be >= 1")
        if self.n_workers < 1:
            raise ValueError(f"n_workers must be >= 1, got {self.n_workers}")

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["config_overrides"] = json.loads(json.dumps(dict(self.config_overrides)))
        return d

    def run_id(self) -> str:
        """``method__scenario__demand__shield|noshield__s<seed>__<hash of the rest>``."""
        rest = {k: v for k, v in self.as_dict().items()
                if k not in ("method", "scenario", "demand", "shield", "seed")}
        digest = hashlib.sha256(json.dumps(rest, sort_keys=True).encode()).hexdigest()[:8]
        safe = "".join(ch if ch.isalnum() or ch in "-_." else "-" for ch in self.scenario)
        return (f"{self.method}__{safe}__{self.demand}__"
                f"{'shield' if self.shield else 'noshield'}__s{self.seed}__{digest}")


def method_config(spec: RunSpec) -> Any:
    """The method's config with the spec's overrides; unless ``cost_limit`` is overridden,
    the limit calibrated for the scenario's family and demand (configs/limits/cost_limits.toml)."""
    config = load_config(method_module(spec.method).CONFIG, spec.method, spec.config_overrides)
    if "cost_limit" not in spec.config_overrides:
        limit = calibrated_cost_limit(spec.scenario, spec.demand)
        if limit is not None:
            config = dataclasses.replace(config, cost_limit=limit)
    return config


def make_algorithm(spec: RunSpec, config: Any, env: Any, seed: int) -> Algorithm:
    algo: Algorithm = method_module(spec.method).ALGORITHM(config, env_spec_of(env), seed=seed)
    return algo


def make_run_env(spec: RunSpec, config: Any, seed: int, episode_s: float | None = None) -> Any:
    cls = method_module(spec.method).ALGORITHM
    return build_env(spec.scenario, demand=spec.demand, seed=seed, shield=spec.shield,
                     action_type=cls.action_type,
                     episode_s=spec.episode_s if episode_s is None else episode_s,
                     av_share=spec.av_share, intervention_cost=config.intervention_cost,
                     action_base=config.action_base)


# ---------------------------------------------------------------------- files
def write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
    write_atomic(path, buf.getvalue())


def versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for p in VERSION_PACKAGES:
        try:
            out[p] = version(p)
        except PackageNotFoundError:
            out[p] = "not installed"
    return out


def git_revision() -> str | None:
    """HEAD's commit, with ``-dirty`` appended when tracked files differ from it (then the
    commit alone does not identify the code that ran); None outside a git checkout."""
    here = Path(__file__).parent
    try:
        got = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here,
                             capture_output=True, text=True, timeout=10, check=True)
        dirty = subprocess.run(["git", "diff", "--quiet", "HEAD", "--"], cwd=here,
                               capture_output=True, timeout=10).returncode == 1
    except (OSError, subprocess.SubprocessError):
        return None
    rev = got.stdout.strip()
    return (rev + "-dirty" if dirty else rev) or None


def _finite(x: Any) -> Any:
    return None if isinstance(x, float) and not math.isfinite(x) else x


# ---------------------------------------------------------------------- trainer
@dataclass
class TrainerState:
    env_steps: int = 0
    episodes: int = 0
    updates: int = 0
    next_eval: int = 0
    wall_s: float = 0.0
    train_log: list[dict[str, Any]] = field(default_factory=list)
    evaluations: list[dict[str, Any]] = field(default_factory=list)
    last_update: dict[str, float] = field(default_factory=dict)


class Trainer:
    """The in-process loop (``n_workers=1``); :mod:`rarl_safe.learners.parallel` reuses its
    logging, evaluation and checkpoint parts."""

    #: Checkpoint at an episode end when this many wall seconds passed since the last one
    #: (or an evaluation just ran); any episode end is an exact resume point.
    checkpoint_every_s: float = 30.0

    def __init__(self, spec: RunSpec, run_dir: Path, progress: Progress | None) -> None:
        self.spec, self.run_dir, self.progress = spec, Path(run_dir), progress
        self.config = method_config(spec)
        # small networks: one intra-op thread is fastest, and 2 cores are shared with SUMO
        torch.set_num_threads(self.config.torch_threads)
        self.rng = np.random.default_rng([spec.seed, 0x7EA1])
        self.env = make_run_env(spec, self.config, spec.seed)
        self.algo = make_algorithm(spec, self.config, self.env, spec.seed)
        self.warm_start: dict[str, float] = {}
        if spec.init is not None:  # a restored checkpoint overwrites this (it is in there)
            from rarl_safe.learners.warmstart import load_demos, warm_start

            self.warm_start = warm_start(self.algo, load_demos(Path(spec.init)))
        self.collector = Collector(self.env, self.rng, learn_from=self.config.learn_from,
                                   cost_limit=self.config.cost_limit)
        self.st = TrainerState(next_eval=spec.eval_every_steps)
        self._writer: Any = None
        self._last_checkpoint = time.perf_counter()
        self._speed = (0.0, 0)  # controlled vehicle-steps' speed sum and count this episode
        self._grad_hooks = guard_gradients(self.algo, self.where)
        self._weights = WeightGuard(self.algo)

    def where(self) -> str:
        """"at update 7 (env step 640)", for the messages of a failed run."""
        return f"at update {self.st.updates + 1} (env step {self.st.env_steps})"

    # ---- checkpoints
    def checkpoint(self) -> None:
        st = dataclasses.asdict(self.st)
        st["train_log"] = json.dumps(st["train_log"])
        st["evaluations"] = json.dumps(st["evaluations"])
        st["last_update"] = json.dumps(st["last_update"])
        save_checkpoint(self.run_dir / CHECKPOINT, {
            "algo": self.algo.state_dict(), "trainer": st,
            "rng": json.dumps(self.rng.bit_generator.state),
            "collector": {"episode": self.collector.episode,
                          "next_key": self.collector._next_key},
            "torch_rng": torch.get_rng_state(), "spec": json.dumps(self.spec.as_dict())})

    def restore(self) -> bool:
        """Continue from the checkpoint, if there is one; :class:`CheckpointError` naming it
        when it is corrupted (:func:`load_checkpoint`) or does not fit this run."""
        path = self.run_dir / CHECKPOINT
        if not path.exists():
            return False
        ck = load_checkpoint(path)
        try:
            spec = json.loads(ck["spec"])
            if spec != self.spec.as_dict():
                raise CheckpointError(f"checkpoint {path} belongs to another spec: {spec}")
            t = dict(ck["trainer"])
            for k in ("train_log", "evaluations", "last_update"):
                t[k] = json.loads(t[k])
            st = TrainerState(**t)
            self.algo.load_state_dict(ck["algo"])
            self.rng.bit_generator.state = json.loads(ck["rng"])
            self.collector.episode = int(ck["collector"]["episode"])
            self.collector._next_key = int(ck["collector"]["next_key"])
            torch.set_rng_state(ck["torch_rng"])
        except CheckpointError:
            raise
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            raise CheckpointError(f"checkpoint {path}: does not fit this run "
                                  f"({type(err).__name__}: {err})") from None
        total = self.spec.total_env_steps
        counters = {"env_steps": st.env_steps, "episodes": st.episodes, "updates": st.updates}
        if not 0 <= st.env_steps <= total or min(counters.values()) < 0 \
                or not st.next_eval > 0 or not math.isfinite(st.wall_s):
            raise CheckpointError(f"checkpoint {path}: inconsistent counters {counters}, "
                                  f"next_eval {st.next_eval}, wall_s {st.wall_s} (the budget "
                                  f"is {total} env steps)")
        try:
            check_state_tree(ck["algo"], "in the checkpoint")
            check_weights(self.algo, "in the checkpoint")
        except NonFiniteError as err:
            raise CheckpointError(f"checkpoint {path}: {err}") from None
        self.st = st
        return True

    def record(self, tr: Transition) -> None:
        """Hand one step to the learner, after checking its inputs are finite."""
        check_transition(tr, f"at env step {self.st.env_steps}")
        self.algo.record(tr)

    # ---- logs
    def writer(self) -> Any:
        if self._writer is None:
            from torch.utils.tensorboard import SummaryWriter

            self._writer = SummaryWriter(str(self.run_dir / "tensorboard"),
                                         purge_step=self.st.env_steps or None)
        return self._writer

    def log_episode(self, end: dict[str, Any]) -> None:
        s = end["summary"]
        env_stats = end.get("env_stats", {})
        coll = env_stats.get("collisions", {})
        speed_sum, speed_n = self._speed
        self._speed = (0.0, 0)
        row = {"env_steps": self.st.env_steps, "episode": self.st.episodes,
               "episode_return_mean": s["return_mean"], "cost_mean": s["cost_mean"],
               "violation_rate": s["violation_rate"], "agents": int(s["agents"]),
               # per-agent-step reward sums (eq. 18 of the seed: experiments/metrics.py)
               **{k: s[k] for k in ("step_reward_n", "step_reward_sum", "step_reward_sq_sum")
                  if k in s},
               # training-episode traffic (whole episode, no warm-up: a learning curve, not
               # the evaluation's metric)
               "collisions_total": coll.get("total"),
               "collisions_at_fault": coll.get("controlled_at_fault"),
               "mean_speed_mps": speed_sum / speed_n if speed_n else None,
               "throughput_vph_episode": (float(sum(env_stats["throughput_vph"].values()))
                                          if env_stats.get("throughput_vph") else None),
               "lambda": self.algo.lagrange_multiplier(), "updates": self.st.updates,
               **{k: _finite(float(v)) for k, v in self.st.last_update.items()
                  if k != "lambda"}}
        self.st.train_log.append(row)
        w = self.writer()
        for k, v in row.items():
            if isinstance(v, int | float) and k not in ("env_steps", "episode"):
                w.add_scalar(f"train/{k}", v, self.st.env_steps)
        write_csv(self.run_dir / "train_log.csv", self.st.train_log)

    def evaluate(self) -> None:
        from rarl_safe.learners.evaluation import evaluate

        env = make_run_env(self.spec, self.config, self.spec.eval_seed_base,
                           eval_episode_s(self.spec))
        warmup = 0.0 if eval_episode_s(self.spec) == self.spec.episode_s else \
            self.spec.eval_warmup_s
        ev = evaluate(self.algo, env, episodes=self.spec.eval_episodes,
                      seed_base=self.spec.eval_seed_base, cost_limit=self.config.cost_limit,
                      learn_from=self.config.learn_from, warmup_s=warmup,
                      # the recogniser's accuracy is reported from the final evaluation only
                      recognise=self.st.env_steps >= self.spec.total_env_steps)
        ev = {"env_steps": self.st.env_steps, **{k: _finite(v) for k, v in ev.items()}}
        self.st.evaluations.append(ev)
        w = self.writer()
        for k, v in ev.items():
            if isinstance(v, int | float) and k != "env_steps":
                w.add_scalar(f"eval/{k}", v, self.st.env_steps)
        write_json_atomic(self.run_dir / "evaluations.json", self.st.evaluations, indent=None)

    def report(self) -> None:
        if self.progress is not None:
            self.progress({"env_steps": self.st.env_steps,
                           "total_env_steps": self.spec.total_env_steps})

    def after_episode(self, end: dict[str, Any] | None, t0: float) -> None:
        """Episode boundary: log, evaluate when due, checkpoint, report progress."""
        if end is not None:
            self.st.episodes += 1
            self.log_episode(end)
        evaluated = False
        if self.st.env_steps >= self.st.next_eval and self.st.env_steps < \
                self.spec.total_env_steps:
            self.evaluate()
            evaluated = True
            while self.st.next_eval <= self.st.env_steps:
                self.st.next_eval += self.spec.eval_every_steps
        self.st.wall_s += time.perf_counter() - t0
        now = time.perf_counter()
        if evaluated or now - self._last_checkpoint >= self.checkpoint_every_s:
            self.checkpoint()
            self._last_checkpoint = now
            self.report()

    def update_while_ready(self) -> None:
        while self.algo.ready_to_update():
            where = self.where()
            stats = self.algo.update()
            check_update_scalars(stats, where)
            self._weights.check(f"after update {self.st.updates + 1} "
                                f"(env step {self.st.env_steps})")
            self.st.last_update = stats
            self.st.updates += 1

    def train(self) -> None:
        while self.st.env_steps < self.spec.total_env_steps:
            t0 = time.perf_counter()
            end = None
            while end is None and self.st.env_steps < self.spec.total_env_steps:
                tr, end = self.collector.step(self.algo.act, self.st.env_steps + 1)
                if tr is not None:
                    self.st.env_steps += 1
                    self._speed = (self._speed[0] + float(np.maximum(tr.batch.obs[:, 0], 0).sum()),
                                   self._speed[1] + len(tr))
                    self.record(tr)
                    self.update_while_ready()
            if end is None:  # budget spent mid-episode: the episode is dropped
                self.env.close()
                self.collector.running = False
                self.st.wall_s += time.perf_counter() - t0
                break
            self.after_episode(end, t0)

    def close(self) -> None:
        self.env.close()
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def finish(self) -> dict[str, Any]:
        t0 = time.perf_counter()
        if not self.st.evaluations or self.st.evaluations[-1]["env_steps"] != self.st.env_steps:
            self.evaluate()
        self.st.wall_s += time.perf_counter() - t0
        self.checkpoint()  # the final policy (rarl-safe evaluate / shield policy:RUN_DIR)
        result = {"spec": self.spec.as_dict(), "config": config_to_dict(self.config),
                  "versions": versions(), "git_revision": git_revision(),
                  "evaluations": self.st.evaluations, "train_log": self.st.train_log,
                  "wall_s": self.st.wall_s, "warm_start": self.warm_start}
        write_json_atomic(self.run_dir / "result.json", result, indent=1)
        (self.run_dir / FAILED).unlink(missing_ok=True)
        self.report()
        got: dict[str, Any] = read_json(self.run_dir / "result.json")  # what the file says
        return got


def train_run(spec: RunSpec, run_dir: Path, *, resume: bool = True,
              progress: Progress | None = None) -> dict[str, Any]:
    """Train, evaluate and write ``run_dir/result.json`` (contract C2); returns the result.
    With ``resume`` a finished run is returned as is and a checkpoint is continued."""
    run_dir = Path(run_dir)
    done = run_dir / "result.json"
    if resume and done.exists():
        got: dict[str, Any] = read_json(done)  # names the file if it does not parse
        return got
    run_dir.mkdir(parents=True, exist_ok=True)
    if spec.n_workers > 1:
        from rarl_safe.learners.parallel import ParallelTrainer

        trainer: Trainer = ParallelTrainer(spec, run_dir, progress)
    else:
        trainer = Trainer(spec, run_dir, progress)
    try:
        if not (resume and trainer.restore()):
            trainer.report()
        trainer.train()
        return trainer.finish()
    except Exception as err:  # failed, never finished: say so next to the run's files
        write_json_atomic(run_dir / FAILED, {
            "status": "failed", "error": f"{type(err).__name__}: {err}",
            "env_steps": trainer.st.env_steps, "updates": trainer.st.updates,
            "traceback": traceback.format_exc()})
        raise
    finally:
        trainer.close()

"""The two stages a comparison runs besides its training grid, as sweep tasks.

Both are shaped like contract C2 (a frozen spec with ``run_id()`` and ``n_workers``, and
``train_run(spec, run_dir, *, resume, progress)`` that writes ``run_dir/result.json`` last and
atomically), so :func:`rarl_safe.experiments.sweep.run_sweep` runs them with its processes,
resume, retries, failure reports and Ray backend unchanged (``learner_module`` = this module):

* :class:`PretrainTask`: the shared warm-start policy of one (scenario family, demand), made
  once by ``rarl-safe pretrain`` (:func:`rarl_safe.learners.imitation.pretrain`); every
  warm-started run of the grid fits its method to that task's ``demos.npz``
  (``RunSpec.init``). Stored under ``DIR/pretrain/runs/<task id>/``; a run's ``init`` is that
  path *relative to DIR* (the sweep's workers run with DIR as working directory), so run ids
  and committed results name no path of the machine that made them.
* :class:`ReferenceTask`: the sanity reference, a built-in controller (``idm``) driving the
  controlled vehicles, shield on or off, evaluated exactly as the learners' final evaluation
  (same evaluation seeds, episodes, warm-up and measurement window). Stored under
  ``DIR/reference/runs/<task id>/result.json`` with one evaluation and an empty train log.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PRETRAIN_DIR = "pretrain"
REFERENCE_DIR = "reference"
SCRATCH_DIR = "scratch"
#: What a warm-start task leaves when finished (imitation.RESULT_FILE, DEMOS_FILE).
PRETRAIN_FILES = ("pretrain.json", "demos.npz")


def _digest(fields: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:8]


@dataclass(frozen=True)
class PretrainTask:
    """One ``rarl-safe pretrain`` run: the warm-start policy of a family and demand."""

    scenario: str
    """Scenario family id."""
    demand: str
    """Demand level."""
    steps: int
    """Demonstration env steps over all DAgger rounds (``pretrain --steps``)."""
    dagger_rounds: int = 3
    """DAgger rounds (``pretrain --rounds``)."""
    expert: str = "idm"
    """The demonstrating controller (``pretrain --expert``)."""
    seed: int = 0
    """Seed of the demonstrations (``pretrain --seed``), apart from the training seeds."""
    episode_s: float = 60.0
    """Simulated seconds per demonstration episode."""
    av_share: float = 0.3
    """Share of controlled vehicles (the grid's ``av_share``)."""
    n_workers: int = 1
    """Cores the task takes (the sweep's scheduling unit)."""

    def run_id(self) -> str:
        """``pretrain__<scenario>__<demand>__<hash of the rest>``."""
        rest = {k: v for k, v in dataclasses.asdict(self).items()
                if k not in ("scenario", "demand")}
        return f"pretrain__{self.scenario}__{self.demand}__{_digest(rest)}"

    def init_path(self) -> str:
        """The ``RunSpec.init`` of the runs warm-started from this task (relative to DIR)."""
        return f"{PRETRAIN_DIR}/runs/{self.run_id()}"


@dataclass(frozen=True)
class ReferenceTask:
    """A built-in controller evaluated as the learners' final evaluation is."""

    scenario: str
    """Scenario family id."""
    demand: str
    """Demand level."""
    shield: bool
    """Shield on or off (as the learned runs it sits beside)."""
    eval_episodes: int
    """Episodes, on seeds ``eval_seed_base + k``."""
    controller: str = "idm"
    """Built-in controller (``idm`` or ``sumo``)."""
    eval_seed_base: int = 10_000
    """First evaluation seed (``RunSpec.eval_seed_base``)."""
    eval_warmup_s: float = 90.0
    """Seconds before throughput and speed are measured (``RunSpec.eval_warmup_s``)."""
    eval_measure_s: float = 120.0
    """Seconds measured after the warm-up (``RunSpec.eval_measure_s``)."""
    av_share: float = 0.3
    """Share of controlled vehicles."""
    n_workers: int = 1
    """Cores the task takes."""

    def run_id(self) -> str:
        """``<controller>__<scenario>__<demand>__shield|noshield__<hash of the rest>``."""
        rest = {k: v for k, v in dataclasses.asdict(self).items()
                if k not in ("controller", "scenario", "demand", "shield")}
        return (f"{self.controller}__{self.scenario}__{self.demand}__"
                f"{'shield' if self.shield else 'noshield'}__{_digest(rest)}")


#: The sweep loads ``RunSpec`` and ``train_run`` from its learner module; these tasks are not
#: built from keyword lists there, so ``RunSpec`` dispatches on the keys it gets.
def RunSpec(**fields: Any) -> PretrainTask | ReferenceTask:
    """A :class:`ReferenceTask` when ``fields`` has ``controller``, else a :class:`PretrainTask`."""
    return ReferenceTask(**fields) if "controller" in fields else PretrainTask(**fields)


def train_run(spec: PretrainTask | ReferenceTask, run_dir: Path, *, resume: bool = True,
              progress: Any = None) -> dict[str, Any]:
    """Run the task into ``run_dir``; ``result.json`` (written last) marks it finished."""
    from rarl_safe._io import read_json, write_json_atomic

    run_dir = Path(run_dir)
    done = run_dir / "result.json"
    if resume and done.exists():
        got: dict[str, Any] = read_json(done)
        return got
    run_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    spec_dict = {"kind": type(spec).__name__, **dataclasses.asdict(spec)}
    body = _pretrain(spec, run_dir) if isinstance(spec, PretrainTask) else _reference(spec)
    result = {"spec": spec_dict, **body, "wall_s": time.perf_counter() - t0}
    write_json_atomic(done, result, indent=1)
    if progress is not None:
        progress({"env_steps": 1, "total_env_steps": 1})
    return result


def _pretrain(task: PretrainTask, run_dir: Path) -> dict[str, Any]:
    from rarl_safe.learners.imitation import PretrainSpec, pretrain

    spec = PretrainSpec(scenario=task.scenario, demand=task.demand, expert=task.expert,
                        steps=task.steps, dagger_rounds=task.dagger_rounds, seed=task.seed,
                        episode_s=task.episode_s, av_share=task.av_share)
    out = pretrain(spec, run_dir)  # a killed task is redone whole: it is minutes, not hours
    return {"pretrain": out}


def _reference(task: ReferenceTask) -> dict[str, Any]:
    from rarl_safe.learners.calibrated import calibrated_cost_limit
    from rarl_safe.learners.evaluation import evaluate
    from rarl_safe.learners.expert import ExpertPolicy
    from rarl_safe.learners.rollout import build_env
    from rarl_safe.learners.run import git_revision, versions

    env = build_env(task.scenario, demand=task.demand, seed=task.eval_seed_base,
                    shield=task.shield, action_type="continuous",
                    episode_s=task.eval_warmup_s + task.eval_measure_s,
                    av_share=task.av_share, intervention_cost=0.0)
    policy = ExpertPolicy(task.controller, env)
    limit = calibrated_cost_limit(task.scenario, task.demand)
    ev = evaluate(policy, env, episodes=task.eval_episodes, seed_base=task.eval_seed_base,
                  cost_limit=0.0 if limit is None else limit, learn_from="executed",
                  warmup_s=task.eval_warmup_s)
    return {"evaluations": [{"env_steps": 0, **ev}], "train_log": [],
            "versions": versions(), "git_revision": git_revision()}

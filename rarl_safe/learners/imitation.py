"""``rarl-safe pretrain``: demonstrations by an expert with DAgger relabelling, behaviour
cloning of the shared actor, a checkpoint (docs/learners/imitation.md).

:func:`pretrain` runs ``dagger_rounds`` rounds of ``steps / dagger_rounds`` environment steps:

* round 0: the expert (:class:`~rarl_safe.learners.expert.ExpertPolicy`, ``idm`` or ``sumo``)
  drives every controlled vehicle; each agent-step is stored with the expert's action;
* round ``k >= 1`` (DAgger, Ross et al. 2011): each agent-step is driven by the expert with
  probability ``beta^k`` and by the current behaviour-cloned policy otherwise (mean action),
  and *every* state visited is labelled with what the expert would have done there, so the
  data cover the states the learner itself reaches;
* after every round the shared actor (a MAPPO actor-critic: the Gaussian actor all PPO-family
  methods share) is refitted on all data so far (:func:`~rarl_safe.learners.warmstart.warm_start`:
  BC of the actor, regression of the critics).

``OUT`` gets ``demos.npz`` (every labelled agent-step: what ``train --init OUT`` fits any of
the six methods to), ``policy.pt`` (the cloned MAPPO learner's state) and ``pretrain.json``
(the spec, per-round statistics, and the cloned policy's and the expert's driving on
``eval_episodes`` held-out seeds: collisions, speed, return, cost; written atomically).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from rarl_safe.learners.base import ActOutput, AgentBatch
from rarl_safe.learners.expert import ExpertPolicy
from rarl_safe.learners.rollout import Collector, build_env
from rarl_safe.learners.warmstart import DEMOS_FILE, Demos, warm_start

POLICY_FILE = "policy.pt"
RESULT_FILE = "pretrain.json"


@dataclass(frozen=True)
class PretrainSpec:
    scenario: str
    """Scenario id (or the toy task, whose expert is 'optimal')."""
    demand: str = "medium"
    """Demand level."""
    expert: str = "idm"
    """'idm' or 'sumo' (the built-in controllers); 'optimal' on the toy task."""
    steps: int = 6_000
    """Environment steps of demonstrations over all rounds."""
    dagger_rounds: int = 3
    """Rounds; round 0 is the expert alone, the later ones DAgger."""
    beta: float = 0.5
    """Round k drives with the expert with probability beta^k per agent-step."""
    epochs: int = 20
    """Fitting passes over the data after each round."""
    seed: int = 0
    """Seed of the episode draws and of the networks."""
    episode_s: float = 60.0
    """Simulated seconds per episode."""
    av_share: float = 0.3
    """Share of the vehicles that are controlled."""
    eval_episodes: int = 2
    """Held-out episodes (seeds 20_000 + k) on which the clone and the expert are compared."""

    def __post_init__(self) -> None:
        if self.steps < 1 or self.dagger_rounds < 1 or self.epochs < 1:
            raise ValueError(f"steps ({self.steps}), dagger_rounds ({self.dagger_rounds}) and "
                             f"epochs ({self.epochs}) must be >= 1")
        if not 0.0 <= self.beta <= 1.0:
            raise ValueError(f"beta must be in [0, 1], got {self.beta}")


EVAL_SEED_BASE = 20_000


class _Mixed:
    """Round ``k``'s behaviour: expert with probability ``beta^k`` per row, else the clone."""

    def __init__(self, expert: ExpertPolicy, clone: Any, p_expert: float,
                 rng: np.random.Generator, base: ExpertPolicy | None = None) -> None:
        self.expert, self.clone, self.p, self.rng = expert, clone, p_expert, rng
        self.base = base
        self.labels: np.ndarray = np.zeros((0, 2))
        self.base_labels: np.ndarray = np.zeros((0, 2))

    def __call__(self, batch: AgentBatch) -> ActOutput:
        accel, lc = self.expert.label(batch)
        self.labels = np.stack([accel, lc.astype(float)], axis=1)
        # idm's command at the state: the base of the residual layout (action_base = 'idm')
        if self.expert.name == "idm":
            self.base_labels = self.labels
        elif self.base is not None:
            b_accel, b_lc = self.base.label(batch)
            self.base_labels = np.stack([b_accel, b_lc.astype(float)], axis=1)
        else:
            self.base_labels = np.full_like(self.labels, np.nan)
        expert_act = self.expert.encode(accel, lc)
        if self.p >= 1.0 or self.clone is None:
            return ActOutput(expert_act)
        mine = self.clone.act(batch, deterministic=True).actions
        use = self.rng.random(len(batch)) < self.p
        if expert_act.ndim == 2:
            return ActOutput(np.where(use[:, None], expert_act, mine))
        return ActOutput(np.where(use, expert_act, mine))


def _collect(col: Collector, behaviour: _Mixed, expert: ExpertPolicy, steps: int,
             step0: int, rows: dict[str, list[np.ndarray]]) -> int:
    done_steps = 0
    while done_steps < steps:
        tr, _ = col.step(behaviour, 0)
        if tr is None:
            continue
        b = tr.batch
        lab = behaviour.labels
        for name, value in (("obs", b.obs), ("risk", b.risk), ("keys", b.keys),
                            ("step", np.full(len(b), step0 + done_steps)),
                            ("order_key", b.order_key), ("action", lab),
                            ("action_discrete", expert.encode_discrete(
                                lab[:, 0], lab[:, 1].astype(np.int64))),
                            ("rewards", tr.rewards), ("reward_terms", tr.reward_terms),
                            ("costs", tr.costs), ("done", tr.terminated | tr.truncated),
                            ("context", tr.context),
                            ("base_action", getattr(behaviour, "base_labels", np.full_like(
                                lab, np.nan)))):
            rows.setdefault(name, []).append(np.asarray(value))
        done_steps += 1
    return done_steps


def _demos(rows: dict[str, list[np.ndarray]]) -> Demos:
    return Demos(**{k: np.concatenate(v) for k, v in rows.items()})


def drive_stats(policy: Any, scenario: str, demand: str, spec: PretrainSpec) -> dict[str, Any]:
    """The evaluation's metrics of ``policy`` (or of the expert if None) on the held-out
    seeds."""
    from rarl_safe.learners.evaluation import evaluate

    env = build_env(scenario, demand=demand, seed=EVAL_SEED_BASE, shield=False,
                    action_type="continuous", episode_s=spec.episode_s,
                    av_share=spec.av_share, intervention_cost=0.0)
    algo = policy if policy is not None else ExpertPolicy(spec.expert, env)
    ev = evaluate(algo, env, episodes=spec.eval_episodes, seed_base=EVAL_SEED_BASE,
                  cost_limit=0.0, learn_from="executed")
    keys = ("return_mean", "cost_mean", "collisions_total", "collisions_at_fault",
            "mean_speed_mps", "throughput_veh_per_h")
    return {k: ev[k] for k in keys}


def pretrain(spec: PretrainSpec, out_dir: Path) -> dict[str, Any]:
    """Demonstrations, DAgger and behaviour cloning (module docstring); returns the result."""
    from rarl_safe.learners.run import RunSpec, make_algorithm, method_config, write_atomic

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    env = build_env(spec.scenario, demand=spec.demand, seed=spec.seed, shield=False,
                    action_type="continuous", episode_s=spec.episode_s,
                    av_share=spec.av_share, intervention_cost=0.0)
    expert = ExpertPolicy(spec.expert, env)
    base = ExpertPolicy("idm", env) if spec.expert == "sumo" else None
    run = RunSpec("mappo", spec.scenario, spec.demand, False, spec.seed, 1, 1, 1)
    clone: Any = None
    rng = np.random.default_rng([spec.seed, 0xDA66E5])
    col = Collector(env, rng, learn_from="proposed", cost_limit=0.0)
    rows: dict[str, list[np.ndarray]] = {}
    rounds: list[dict[str, Any]] = []
    per_round = int(np.ceil(spec.steps / spec.dagger_rounds))
    collected = 0
    try:
        for k in range(spec.dagger_rounds):
            p_expert = spec.beta ** k
            behaviour = _Mixed(expert, clone, p_expert, rng, base)
            n = _collect(col, behaviour, expert, min(per_round, spec.steps - collected),
                         collected, rows)
            collected += n
            demos = _demos(rows)
            clone = make_algorithm(run, method_config(run), env, spec.seed)
            torch.manual_seed(spec.seed)
            fit = warm_start(clone, demos, epochs=spec.epochs)
            rounds.append({"round": k, "p_expert": p_expert, "env_steps": n,
                           "rows": len(demos.obs), **fit})
    finally:
        env.close()
    demos = _demos(rows)
    demos.save(out_dir / DEMOS_FILE)
    torch.save(clone.state_dict(), out_dir / POLICY_FILE)
    result = {"spec": asdict(spec), "rounds": rounds,
              "clone": drive_stats(clone, spec.scenario, spec.demand, spec),
              "expert": drive_stats(None, spec.scenario, spec.demand, spec),
              "wall_s": time.perf_counter() - t0}
    write_atomic(out_dir / RESULT_FILE, json.dumps(result, indent=1))
    return result

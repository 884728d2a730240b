"""The algorithm interface the trainer (:mod:`rarl_safe.learners.run`) drives.

Every method lives in one module named in :data:`rarl_safe.learners.registry.MODULES`; the
module exposes:

* ``CONFIG``: its frozen config dataclass (a subclass of :class:`CommonConfig`; defaults in
  ``rarl_safe/learners/configs/<method>.toml``, loaded by
  :func:`rarl_safe.learners.common.config.load_config`);
* ``ALGORITHM``: its :class:`Algorithm` subclass, built as ``ALGORITHM(config, env_spec,
  seed=seed)``; the class attribute ``action_type`` ("continuous" or "discrete") tells the
  trainer which action space of the environment to build;
* optionally ``TOY_OVERRIDES``: config overrides used by the learnability test on
  :mod:`rarl_safe.learners.toy` (every method must reach the toy's optimum within
  ``TOY_BUDGET_STEPS`` environment steps with its shipped config plus these overrides).

The trainer loop (one process, ``n_workers=1``), per environment step::

    batch = AgentBatch(...)                      # every live agent, stacked rows
    out = algo.act(batch, deterministic=False)   # ActOutput(actions, extras)
    ... env.step(...) ...
    algo.record(Transition(...))                 # executed actions, rewards, costs, next obs
    while algo.ready_to_update():
        log = algo.update()                      # dict[str, float], goes to CSV/TensorBoard

With parallel workers (``n_workers > 1``) each worker holds a copy built from the same
config, receives ``algo.policy_state()`` before each segment, collects
``ceil(algo.collect_steps / n_workers)`` steps with ``act`` and sends the transitions back;
the main process then ``record``\\ s them in worker order and updates while ready.

Rows: all arrays of an :class:`AgentBatch` / :class:`Transition` have one row per live agent
(``A`` rows, A may change every step: agents enter and leave). ``keys`` identifies the agent
across steps and is unique over the whole run (a new episode gives new keys), so storage can
chain an agent's transitions. Parameters are shared across agents (the only option that works
with agents that enter and leave).

What the learner sees with the shield (docs/learners/index.md): ``Transition.actions`` is the
policy's *proposal* by default (``learn_from = "proposed"``) and ``costs`` includes the
shield's intervention cost (``CommonConfig.intervention_cost`` x |executed - proposed
acceleration|); with ``learn_from = "executed"`` the trainer puts the executed (shielded)
action in ``actions`` instead; the proposal is always in ``Transition.proposed``.
On-policy methods recompute the behaviour log-probability of the stored action at update
time (nothing has changed the policy during the rollout), so it is the log-probability of
the action actually learned from.

The auxiliary context head (contract C2): every method trains a classifier of the
ground-truth context label (``Transition.context``, -1 = no label, skipped) on detached
features of its own representation with one shared schedule
(:class:`rarl_safe.learners.common.context.ContextTrainer`: the same head steps per sample in
every method), and answers ``predict_context`` for the evaluation's ``context_accuracy``
(:class:`rarl_safe.learners.common.networks.ContextHead`).

State dicts: ``state_dict()`` returns everything needed to continue exactly (networks,
optimisers, normalisers, multipliers, stored rollout/replay data, torch generator state) as
tensors / numbers / lists / dicts that ``torch.load(weights_only=True)`` accepts (no custom
classes, no numpy arrays: use :func:`to_tensor_tree`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch

from rarl_safe._config import check_field_types

#: Context labels of ``scenarios.sumo.Context`` (0..7); -1 marks "no label".
N_CONTEXTS = 8


@dataclass(frozen=True)
class CommonConfig:
    """Fields every method config has (subclass it: ``@dataclass(frozen=True) class
    MyConfig(CommonConfig)``)."""

    hidden_sizes: tuple[int, ...] = (64, 64)
    """Widths of the hidden layers of every actor/critic network."""
    gamma: float = 0.99
    """Discount factor per environment step."""
    context_coef: float = 0.1
    """Weight of the context cross-entropy in the head's own loss (0 disables the head's
    training; the head trains on detached features, :mod:`rarl_safe.learners.common.context`)."""
    context_lr: float = 3e-3
    """Adam step size of the context head (the same for every method)."""
    context_epochs: int = 4
    """Passes of the context head over the rows recorded since its last training."""
    context_minibatch_rows: int = 256
    """Rows per minibatch of the context head."""
    context_every_steps: int = 128
    """Environment steps between two trainings of the context head."""
    cost_limit: float = 5.0
    """Episode cost limit per agent (sum of per-step costs over the agent's episode); the
    constraint of the constrained methods and the threshold of the evaluation's
    ``constraint_violation_rate``; the same value for every method by default."""
    intervention_cost: float = 0.1
    """Shield intervention cost per m/s² of |executed - proposed acceleration| added to the
    per-step cost when the shield is on (0 = interventions are free; the default 0.1 makes a
    3 m/s² correction cost 0.3, a third of a step of barrier violation, so a learner behind
    the shield still pays for proposals the shield must correct)."""
    learn_from: str = "proposed"
    """'proposed' (default): the learner learns from its own proposal, the shield being part
    of the environment, and pays the intervention cost; 'executed': from the shielded action
    that ran (biases an on-policy gradient: docs/learners/index.md, measured)."""
    action_base: str = "none"
    """'none' (default): the action is the command itself; 'idm': the action is a correction
    to the idm controller's command on the same scene (residual policy learning, SUMO only;
    rarl_safe/learners/residual.py, docs/learners/imitation.md for the measured comparison)."""
    obs_clip: float = 10.0
    """Clip of the normalised observations (in standard deviations)."""
    torch_threads: int = 1
    """torch intra-op threads per process (small networks: 1 is fastest on 2 cores)."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        if self.learn_from not in ("executed", "proposed"):
            raise ValueError(f"learn_from must be 'executed' or 'proposed', got "
                             f"{self.learn_from!r}")
        if self.action_base not in ("none", "idm"):
            raise ValueError(f"action_base must be 'none' or 'idm', got {self.action_base!r}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        if self.cost_limit < 0 or self.intervention_cost < 0 or self.context_coef < 0:
            raise ValueError("cost_limit, intervention_cost and context_coef must be >= 0, got "
                             f"{self.cost_limit}, {self.intervention_cost}, {self.context_coef}")
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ValueError(f"hidden_sizes must be positive widths, got {self.hidden_sizes}")


@dataclass(frozen=True)
class EnvSpec:
    """What a learner needs to know of the environment."""

    obs_dim: int
    """Size of an agent's observation (risk included as the last column when present)."""
    state_dim: int
    """Size of the centralised critic input: ``[own obs, mean obs of the live agents]``."""
    action_type: str
    """'continuous' (Box of ``action_low``..``action_high``) or 'discrete'."""
    action_low: tuple[float, ...] = ()
    """Lower bounds of a continuous action (accel m/s², lane change)."""
    action_high: tuple[float, ...] = ()
    """Upper bounds of a continuous action."""
    n_actions: int = 0
    """Number of discrete actions (0 for continuous)."""
    dt_s: float = 0.1
    """Environment step length [s]."""
    n_contexts: int = N_CONTEXTS
    """Number of context classes of the auxiliary head."""
    reward_weights: tuple[float, ...] = ()
    """The environment's weights of its reward terms (``scenarios.rewards.TERM_NAMES``), so
    a method that splits the reward uses the weights the environment paid with; () = the
    SUMO environment's defaults."""

    @property
    def act_dim(self) -> int:
        return len(self.action_low) if self.action_type == "continuous" else 1


@dataclass
class AgentBatch:
    """The live agents of one step (row r = agent ``keys[r]``)."""

    obs: np.ndarray
    """(A, obs_dim) float32 observations."""
    state: np.ndarray
    """(A, state_dim) float32 centralised states."""
    risk: np.ndarray
    """(A,) posterior risk of each agent (0 without the risk estimator)."""
    keys: np.ndarray
    """(A,) int64 run-unique agent keys."""
    order_key: np.ndarray
    """(A,) position along the road [m] (distance driven since entering; larger is ahead);
    used by Bi-AC's ordering chain."""
    ids: tuple[str, ...] = ()
    """The agent (vehicle) ids of the rows when known (an expert driving them needs them)."""

    def __len__(self) -> int:
        return len(self.keys)


@dataclass
class ActOutput:
    actions: np.ndarray
    """(A, act_dim) float64 for continuous, (A,) int64 for discrete."""
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    """Per-row extras the method wants back in :attr:`Transition.extras` (e.g. the leader
    action Bi-AC conditioned on, DRARL's exploration flag)."""


@dataclass
class Transition:
    """One environment step of every agent that acted in it (rows as in the AgentBatch)."""

    batch: AgentBatch
    """What the agents saw when acting."""
    actions: np.ndarray
    """Executed (shielded) actions, or the proposals with ``learn_from='proposed'``."""
    proposed: np.ndarray
    """The policy's proposals."""
    extras: dict[str, np.ndarray]
    """``ActOutput.extras`` of the step."""
    rewards: np.ndarray
    """(A,) environment rewards."""
    reward_terms: np.ndarray
    """(A, 5) reward terms (``scenarios.rewards.TERM_NAMES``: progress, comfort, lane_change,
    collision, arrival), for methods that weight them themselves."""
    costs: np.ndarray
    """(A,) per-step cost: collision + barrier violation (+ shield intervention cost)."""
    barrier_m: np.ndarray
    """(A,) the ego's smallest barrier value [m] (nan if none/unknown)."""
    intervened: np.ndarray
    """(A,) bool: the shield changed the action."""
    context: np.ndarray
    """(A,) int64 ground-truth context label of the observation ``batch.obs`` (-1: none)."""
    next_obs: np.ndarray
    """(A, obs_dim) observation after the step (the final one for leaving agents)."""
    next_state: np.ndarray
    """(A, state_dim) centralised state after the step."""
    next_risk: np.ndarray
    """(A,) risk after the step."""
    terminated: np.ndarray
    """(A,) bool: the agent left for good (arrival, collision): no bootstrap."""
    truncated: np.ndarray
    """(A,) bool: the episode's time ran out (bootstrap from ``next_state``)."""
    env_steps: int
    """Environment steps of training done so far, this one included."""

    def __len__(self) -> int:
        return len(self.rewards)


class Algorithm(ABC):
    """Base of every method (see the module docstring for the protocol)."""

    action_type: ClassVar[str] = "continuous"

    def __init__(self, config: CommonConfig, env_spec: EnvSpec, *, seed: int) -> None:
        self.config, self.env_spec, self.seed = config, env_spec, seed

    @property
    @abstractmethod
    def collect_steps(self) -> int:
        """Env steps that may be collected with a frozen policy (worker segments)."""

    @abstractmethod
    def act(self, batch: AgentBatch, deterministic: bool = False) -> ActOutput: ...

    @abstractmethod
    def record(self, tr: Transition) -> None: ...

    @abstractmethod
    def ready_to_update(self) -> bool: ...

    @abstractmethod
    def update(self) -> dict[str, float]:
        """One update; returns scalars to log (``lambda`` for Lagrangian methods)."""

    @abstractmethod
    def predict_context(self, batch: AgentBatch) -> np.ndarray:
        """(A,) int64 predicted context labels."""

    @abstractmethod
    def state_dict(self) -> dict[str, Any]: ...

    @abstractmethod
    def load_state_dict(self, state: dict[str, Any]) -> None: ...

    def policy_state(self) -> dict[str, Any]:
        """What a worker copy needs to act like this one (default: everything)."""
        return self.state_dict()

    def load_policy_state(self, state: dict[str, Any]) -> None:
        self.load_state_dict(state)

    def lagrange_multiplier(self) -> float | None:
        """Current lambda of a Lagrangian method (None for the others), for the train log."""
        return None


def to_tensor_tree(value: Any) -> Any:
    """numpy arrays (nested in dicts/lists/tuples) -> tensors, so that ``torch.load`` with
    ``weights_only=True`` accepts the tree."""
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(value))
    if isinstance(value, dict):
        return {k: to_tensor_tree(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_tensor_tree(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def to_numpy_tree(value: Any) -> Any:
    """Inverse of :func:`to_tensor_tree` (tensors -> numpy arrays)."""
    if isinstance(value, torch.Tensor):
        return value.numpy().copy()
    if isinstance(value, dict):
        return {k: to_numpy_tree(v) for k, v in value.items()}
    if isinstance(value, list):
        return [to_numpy_tree(v) for v in value]
    return value

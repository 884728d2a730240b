"""Sweep profiles: the grid of runs and the budget of each run.

A profile is a frozen dataclass: which methods, scenario families, demand levels, seeds and
shield settings make the grid, and one :class:`Budget` that every run of the grid gets. The
command line can narrow or widen the grid (``--methods``, ``--scenarios``, ``--demand``,
``--seeds``, ``--shield``) but never the budget, so all runs of one output directory are
comparable (``rarl-safe report`` refuses to mix budgets).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from rarl_safe._config import check_field_types
from rarl_safe.experiments.stages import PretrainTask, ReferenceTask

#: Method ids of contract C2, in the order of ``rarl_safe.learners.METHODS``.
METHODS: tuple[str, ...] = ("drarl", "rarl-ac", "mappo-l", "macpo", "biac", "mappo")
#: The three scenario families (``scenarios.list_scenarios()``).
SCENARIOS: tuple[str, ...] = ("highway-merge-v0", "intersection-v0", "roundabout-v0")
#: Demand levels (``scenarios.DEMAND_LEVELS``).
DEMANDS: tuple[str, ...] = ("low", "medium", "heavy")
#: The reference of every relative figure: MAPPO without the shield.
REFERENCE_METHOD = "mappo"
REFERENCE_SHIELD = False


#: Plausible ranges of :class:`Budget` and :class:`Profile` (inclusive): beyond them a value is a
#: typo or a unit error, not a budget any machine spends.
MAX_ENV_STEPS = 10**9
MAX_EVAL_EPISODES = 10_000
MAX_EPISODE_S = 24 * 3600.0
MAX_WORKERS = 1024
MAX_SEEDS = 1000


@dataclass(frozen=True)
class Budget:
    """What one run of a profile may spend (the same for every run of the grid). Types are
    strict (a string, a bool or a float where an integer belongs is an error naming the field);
    ranges as documented per field."""

    total_env_steps: int
    """Environment (SUMO) steps of training per run, in [1, 10^9]."""
    eval_every_steps: int
    """Evaluate every this many environment steps (and at the end of training), in
    [1, total_env_steps]."""
    eval_episodes: int
    """Evaluation episodes per evaluation (seeds fixed, separate from training seeds), in
    [1, 10 000]."""
    episode_s: float
    """Simulated seconds per episode (training and evaluation), in (0, 86 400] (a day)."""
    n_workers: int = 1
    """Parallel SUMO processes for the rollouts of one run, in [1, 1024]."""
    av_share: float = 0.3
    """Share of controlled vehicles in the drawn demand, in (0, 1]."""

    def __post_init__(self) -> None:
        check_field_types(self)
        for name, top in (("total_env_steps", MAX_ENV_STEPS), ("eval_every_steps", MAX_ENV_STEPS),
                          ("eval_episodes", MAX_EVAL_EPISODES), ("n_workers", MAX_WORKERS)):
            value = getattr(self, name)
            if not 1 <= value <= top:
                raise ValueError(f"Budget.{name} must be in [1, {top}], got {value!r}")
        if self.eval_every_steps > self.total_env_steps:
            raise ValueError(
                f"Budget.eval_every_steps ({self.eval_every_steps}) exceeds total_env_steps "
                f"({self.total_env_steps}): there would be a single evaluation"
            )
        if not 0.0 < self.episode_s <= MAX_EPISODE_S:
            raise ValueError(f"Budget.episode_s must be in (0, {MAX_EPISODE_S:.0f}] s, "
                             f"got {self.episode_s!r}")
        if not 0.0 < self.av_share <= 1.0:
            raise ValueError(f"Budget.av_share must be in (0, 1], got {self.av_share!r}")


@dataclass(frozen=True)
class WarmStart:
    """The shared warm-start policy of a profile: one ``rarl-safe pretrain`` per (scenario
    family, demand) of the grid, which every run of that family fits its method to before RL
    (``RunSpec.init``; :mod:`rarl_safe.experiments.stages`)."""

    steps: int
    """Demonstration env steps over all DAgger rounds, in [1, 10^9]."""
    rounds: int = 3
    """DAgger rounds (round 0: the expert alone), in [1, 100]."""
    expert: str = "idm"
    """The demonstrating controller: ``idm`` or ``sumo``."""
    seed: int = 0
    """Seed of the demonstrations (the same for every run: one shared policy per family)."""
    episode_s: float = 60.0
    """Simulated seconds per demonstration episode, in (0, 86 400]."""

    def __post_init__(self) -> None:
        check_field_types(self)
        if not 1 <= self.steps <= MAX_ENV_STEPS:
            raise ValueError(f"WarmStart.steps must be in [1, {MAX_ENV_STEPS}], got {self.steps}")
        if not 1 <= self.rounds <= 100:
            raise ValueError(f"WarmStart.rounds must be in [1, 100], got {self.rounds}")
        if self.expert not in ("idm", "sumo"):
            raise ValueError(f"WarmStart.expert must be 'idm' or 'sumo', got {self.expert!r}")
        if not 0.0 < self.episode_s <= MAX_EPISODE_S:
            raise ValueError(f"WarmStart.episode_s must be in (0, {MAX_EPISODE_S:.0f}] s, "
                             f"got {self.episode_s!r}")


def _frozen(mapping: Mapping[str, Mapping[str, Any]]) -> Mapping[str, Mapping[str, Any]]:
    return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in mapping.items()})


@dataclass(frozen=True)
class Profile:
    """A named grid of runs with one budget."""

    name: str
    """Profile id (``--profile``)."""
    description: str
    """One line for ``--help`` and the report."""
    budget: Budget
    """Budget of every run."""
    methods: tuple[str, ...] = METHODS
    """Method ids (contract C2)."""
    scenarios: tuple[str, ...] = SCENARIOS
    """Scenario ids."""
    demands: tuple[str, ...] = DEMANDS
    """Demand levels."""
    seeds: int = 5
    """Training seeds 0 .. seeds-1, seeds in [1, 1000]."""
    shields: tuple[bool, ...] = (True, False)
    """Shield settings of the grid (each run is one of them)."""
    config_overrides: Mapping[str, Mapping[str, Any]] = field(
        default_factory=lambda: MappingProxyType({})
    )
    """Method id -> method config keys to override (e.g. smaller batches for tiny budgets)."""
    warm_start: WarmStart | None = None
    """The shared warm-start policy of every run (None: every run from random weights)."""
    scratch_methods: tuple[str, ...] = ()
    """Methods of the optional from-scratch arm (``compare --from-scratch``): the same grid
    and budget from random weights, in ``DIR/scratch``, to show what the warm start changes."""
    reference_controller: str | None = None
    """Built-in controller evaluated beside the learned runs (same evaluation seeds and
    shield settings) as a sanity reference, in ``DIR/reference``; None: none."""

    def __post_init__(self) -> None:
        check_field_types(self)
        if self.scratch_methods:
            _check_subset("scratch_methods", self.scratch_methods, METHODS)
        if self.reference_controller not in (None, "idm", "sumo"):
            raise ValueError("Profile.reference_controller must be None, 'idm' or 'sumo', got "
                             f"{self.reference_controller!r}")
        _check_subset("methods", self.methods, METHODS)
        _check_subset("scenarios", self.scenarios, SCENARIOS)
        _check_subset("demands", self.demands, DEMANDS)
        if self.config_overrides:
            _check_subset("config_overrides", tuple(self.config_overrides), METHODS)
        if not 1 <= self.seeds <= MAX_SEEDS:
            raise ValueError(f"Profile.seeds must be in [1, {MAX_SEEDS}], got {self.seeds!r}")
        if not self.shields or len(set(self.shields)) != len(self.shields):
            raise ValueError(f"Profile.shields must be distinct and non-empty: {self.shields}")
        object.__setattr__(self, "config_overrides", _frozen(self.config_overrides))

    def narrowed(
        self,
        *,
        methods: Sequence[str] | None = None,
        scenarios: Sequence[str] | None = None,
        demands: Sequence[str] | None = None,
        seeds: int | None = None,
        shields: Sequence[bool] | None = None,
    ) -> Profile:
        """The same profile and budget with some grid axes replaced (None keeps the axis)."""
        changes: dict[str, Any] = {}
        if methods is not None:
            changes["methods"] = tuple(methods)
            changes["scratch_methods"] = tuple(m for m in self.scratch_methods if m in methods)
        if scenarios is not None:
            changes["scenarios"] = tuple(scenarios)
        if demands is not None:
            changes["demands"] = tuple(demands)
        if seeds is not None:
            changes["seeds"] = seeds
        if shields is not None:
            changes["shields"] = tuple(shields)
        return dataclasses.replace(self, **changes)

    def spec_fields(self) -> list[dict[str, Any]]:
        """Keyword arguments of ``RunSpec`` for every run of the grid, in a fixed order.

        The order interleaves methods within each (seed, scenario, demand, shield) cell, so
        that a sweep stopped early has comparable runs of every method rather than all runs
        of the first method.
        """
        budget = dataclasses.asdict(self.budget)
        inits = {(t.scenario, t.demand): t.init_path() for t in self.pretrain_tasks()}
        out: list[dict[str, Any]] = []
        for seed in range(self.seeds):
            for scenario in self.scenarios:
                for demand in self.demands:
                    for shield in self.shields:
                        for method in self.methods:
                            out.append(
                                {
                                    "method": method,
                                    "scenario": scenario,
                                    "demand": demand,
                                    "shield": shield,
                                    "seed": seed,
                                    **budget,
                                    "config_overrides": dict(
                                        self.config_overrides.get(method, {})
                                    ),
                                    # only when warm-started: a C2 RunSpec without
                                    # ``init`` (the tests' double) still builds the rest
                                    **({"init": inits[(scenario, demand)]}
                                       if (scenario, demand) in inits else {}),
                                }
                            )
        return out

    def pretrain_tasks(self) -> list[PretrainTask]:
        """The warm-start tasks: one per (scenario, demand) of the grid (none without
        ``warm_start``)."""
        ws = self.warm_start
        if ws is None:
            return []
        return [PretrainTask(scenario=s, demand=d, steps=ws.steps, dagger_rounds=ws.rounds,
                             expert=ws.expert, seed=ws.seed, episode_s=ws.episode_s,
                             av_share=self.budget.av_share)
                for s in self.scenarios for d in self.demands]

    def scratch_arm(self) -> Profile | None:
        """The from-scratch arm: the scratch methods, the same grid and budget, no warm start
        (None when the profile has no such arm or no warm start to compare with)."""
        if not self.scratch_methods or self.warm_start is None:
            return None
        return dataclasses.replace(self, methods=self.scratch_methods, warm_start=None,
                                   scratch_methods=(), reference_controller=None)

    def reference_tasks(self) -> list[ReferenceTask]:
        """The sanity reference: the controller on every (scenario, demand, shield) of the
        grid, on the runs' evaluation seeds and episodes."""
        if self.reference_controller is None:
            return []
        return [ReferenceTask(scenario=s, demand=d, shield=sh,
                              eval_episodes=self.budget.eval_episodes,
                              controller=self.reference_controller,
                              av_share=self.budget.av_share)
                for s in self.scenarios for d in self.demands for sh in self.shields]


def _check_subset(what: str, values: Sequence[str], allowed: Sequence[str]) -> None:
    if not values:
        raise ValueError(f"Profile.{what} is empty")
    unknown = [v for v in values if v not in allowed]
    if unknown:
        raise ValueError(f"unknown {what} {unknown}; valid values are {list(allowed)}")
    if len(set(values)) != len(values):
        raise ValueError(f"Profile.{what} has duplicates: {list(values)}")


#: Training env steps per run of the ``standard`` profile. The issue asks for the plateau
#: measured in "Learners that drive" (not landed when this was written): until then this is
#: what fits the 2-core machine with 8 evaluations of 5 x 210-s episodes per run (the
#: evaluations, 84,000 env steps per run, cost more than this training); set it to the
#: measured plateau when there is one (``rarl-safe compare --profile standard --estimate``
#: prints the wall time it then needs).
STANDARD_ENV_STEPS = 24_000
#: Evaluations along training of a ``standard`` run (the last one at the end).
STANDARD_EVALUATIONS = 8
#: The action layout of the comparison's runs (``CommonConfig.action_base``, the same for
#: every method): corrections to idm's command, so that a warm-started policy drives
#: exactly like its idm expert before any RL (the plain clone of idm collides several times
#: per evaluation episode: docs/learners/imitation.md) and RL starts from policies that drive.
COMPARISON_ACTION_BASE = "idm"


def _with_action_base(overrides: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """``overrides`` with :data:`COMPARISON_ACTION_BASE` set for every method."""
    return {m: {**overrides.get(m, {}), "action_base": COMPARISON_ACTION_BASE} for m in METHODS}

PROFILES: dict[str, Profile] = {
    "smoke": Profile(
        name="smoke",
        description="CI: every method with and without the shield on the highway, tiny budgets",
        budget=Budget(total_env_steps=300, eval_every_steps=150, eval_episodes=1, episode_s=15.0),
        scenarios=("highway-merge-v0",),
        demands=("medium",),
        seeds=1,
        # Update schedules shrunk so that every method updates a few times within the budget.
        config_overrides={
            **{m: {"rollout_steps": 100} for m in ("rarl-ac", "mappo-l", "macpo", "biac", "mappo")},
            "drarl": {"learning_starts": 100, "batch_size": 64, "eps_decay_steps": 200},
        },
    ),
    "quick": Profile(
        name="quick",
        description="the demo: every method x shield on/off x 3 families, medium demand, from "
        "a shared warm start, under 20 min on 2 cores (far too small for conclusions)",
        # one evaluation, at the end: an evaluation episode (90 s warm-up + 120 s) costs more
        # than the whole training, and the 20-minute limit of `make demo` leaves room for one
        budget=Budget(total_env_steps=2000, eval_every_steps=2000, eval_episodes=1, episode_s=60.0),
        demands=("medium",),
        # two seeds: the smallest number that gives a (wide) bootstrap interval
        seeds=2,
        # Exploration and replay warm-up scaled to the budget (the defaults assume 10^5+ steps).
        config_overrides=_with_action_base(
            {"drarl": {"learning_starts": 250, "eps_decay_steps": 1000}}),
        # every run from one shared imitation policy per family, so that the tables describe
        # policies that drive (2,000 RL steps alone leave random ones)
        warm_start=WarmStart(steps=1500),
        reference_controller="idm",
    ),
    "standard": Profile(
        name="standard",
        description="the comparison: every method x shield on/off x 3 families, medium demand, "
        "5 seeds, every run from one shared warm-start policy per family, 8 evaluations of "
        "5 episodes (120 s measured after 90 s warm-up)",
        budget=Budget(total_env_steps=STANDARD_ENV_STEPS,
                      eval_every_steps=STANDARD_ENV_STEPS // STANDARD_EVALUATIONS,
                      eval_episodes=5, episode_s=60.0),
        demands=("medium",),
        # five: the fewest seeds whose 15 (seed, family) pairs let a paired test survive Holm
        # over 16 rows (smallest p 1/20,001: sampled above 14 pairs); more do not fit 2 cores
        # (docs/compare.md)
        seeds=5,
        # DRARL's exploration and replay warm-up scaled to the budget (defaults: 10^5+ steps)
        config_overrides=_with_action_base({"drarl": {
            "learning_starts": 1000, "eps_decay_steps": STANDARD_ENV_STEPS // 2}}),
        warm_start=WarmStart(steps=6000),
        scratch_methods=("drarl", "rarl-ac", "mappo"),
        reference_controller="idm",
    ),
    "paper": Profile(
        name="paper",
        description="full grid: every method x shield on/off x 3 families x 3 demands x 5 seeds",
        budget=Budget(
            total_env_steps=1_000_000, eval_every_steps=50_000, eval_episodes=10, episode_s=300.0,
            n_workers=2,
        ),
        seeds=5,
    ),
}

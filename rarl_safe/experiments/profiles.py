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

    def __post_init__(self) -> None:
        check_field_types(self)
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
                                }
                            )
        return out


def _check_subset(what: str, values: Sequence[str], allowed: Sequence[str]) -> None:
    if not values:
        raise ValueError(f"Profile.{what} is empty")
    unknown = [v for v in values if v not in allowed]
    if unknown:
        raise ValueError(f"unknown {what} {unknown}; valid values are {list(allowed)}")
    if len(set(values)) != len(values):
        raise ValueError(f"Profile.{what} has duplicates: {list(values)}")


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
        description="every method x shield on/off x 3 families, medium demand, under 30 min "
        "on 2 cores (budgets far too small for conclusions about the methods)",
        budget=Budget(total_env_steps=2000, eval_every_steps=1000, eval_episodes=1, episode_s=60.0),
        demands=("medium",),
        # two seeds: the smallest number that gives a (wide) bootstrap interval
        seeds=2,
        # Exploration and replay warm-up scaled to the budget (the defaults assume 10^5+ steps).
        config_overrides={"drarl": {"learning_starts": 250, "eps_decay_steps": 1000}},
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

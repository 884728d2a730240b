"""Every typed config of the package is strict about types, in Python and from TOML.

Walks every field of every config dataclass: a value of the wrong type (a string or a bool
where a number belongs, a number where a bool belongs, a float where an int belongs, ...)
is rejected naming the field, never coerced, whether the dataclass is built directly or
from a mapping (a TOML table) through ``config_from_dict``.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any

import pytest

from rarl_safe._config import ConfigTypeError, config_from_dict, type_problem
from rarl_safe.experiments.profiles import Budget, Profile
from rarl_safe.learners.common.lagrange import LagrangeConfig
from rarl_safe.learners.registry import METHODS, method_module
from rarl_safe.replay.config import ReplayConfig
from rarl_safe.risk.config import (
    AggressivenessConfig,
    EnsembleConfig,
    FeatureConfig,
    KalmanConfig,
    LabelConfig,
    ParticleFilterConfig,
    RiskConfig,
)
from rarl_safe.shield import ShieldConfig
from rarl_safe.shield.config import RiskSchedule
from rarl_safe.shield.mpc import MPCConfig
from rarl_safe.shielded_sumo.platoon import PlatoonConfig
from rarl_safe.shielded_sumo.run.config import ShieldRunConfig
from scenarios._types import FieldTypeError
from scenarios.demand import DemandConfig

CONFIGS: list[type] = [
    ShieldConfig,
    RiskSchedule,
    MPCConfig,
    FeatureConfig,
    AggressivenessConfig,
    ParticleFilterConfig,
    KalmanConfig,
    EnsembleConfig,
    LabelConfig,
    RiskConfig,
    ReplayConfig,
    ShieldRunConfig,
    LagrangeConfig,
    PlatoonConfig,
    Budget,
    Profile,
    DemandConfig,
    *(method_module(m).CONFIG for m in METHODS),
]
#: Values for fields without a default.
REQUIRED: dict[str, Any] = {
    "scenario": "highway-merge-v0",
    "controller": "idm",
    "total_env_steps": 100,
    "eval_every_steps": 50,
    "eval_episodes": 1,
    "episode_s": 10.0,
    "name": "x",
    "description": "a profile",
    "budget": Budget(total_env_steps=100, eval_every_steps=50, eval_episodes=1, episode_s=10.0),
}


def _wrong_values(hint: Any) -> list[Any]:
    """Values that do not have the type ``hint`` (none for unchecked annotations)."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        inner = [h for h in typing.get_args(hint) if h is not type(None)]
        return [v for h in inner for v in _wrong_values(h) if type_problem(hint, v)]
    if hint is float:
        return ["1.0", True]
    if hint is int:
        return [1.5, True, "1"]
    if hint is bool:
        return [1, "true", 0.0]
    if hint is str:
        return [1, True]
    if typing.get_origin(hint) is tuple:
        return ["1.0", 1.0]
    if typing.get_origin(hint) in (Mapping, dict):
        return ["1.0", ("mappo",)]
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return ["default"]
    return []


def _cases() -> list[tuple[type, str, Any]]:
    out = []
    for cls in CONFIGS:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            out += [(cls, f.name, v) for v in _wrong_values(hints[f.name])]
    return out


def _required(cls: type) -> dict[str, Any]:
    return {
        f.name: REQUIRED[f.name]
        for f in dataclasses.fields(cls)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    }


@pytest.mark.parametrize("cls", CONFIGS, ids=lambda c: c.__name__)
def test_defaults_have_their_types(cls: type) -> None:
    cls(**_required(cls))


@pytest.mark.parametrize(
    ("cls", "name", "value"), _cases(), ids=lambda p: getattr(p, "__name__", repr(p))
)
def test_wrong_type_is_rejected_naming_the_field(cls: type, name: str, value: Any) -> None:
    # scenarios imports nothing from rarl_safe: its configs have their own (equally strict) check
    error = FieldTypeError if cls.__module__.startswith("scenarios") else ConfigTypeError
    with pytest.raises(error, match=rf"{cls.__name__}\.{name} must be"):
        cls(**{**_required(cls), name: value})
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{name} must be"):
        config_from_dict(cls, {**_required(cls), name: value})


def test_every_config_field_is_checked() -> None:
    """No config field escapes the strict check by an annotation it does not understand."""
    unchecked = []
    for cls in CONFIGS:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if not _wrong_values(hints[f.name]):
                unchecked.append(f"{cls.__name__}.{f.name}: {hints[f.name]}")
    assert not unchecked, f"annotations the strict type check does not cover: {unchecked}"


def test_numbers_are_not_coerced_from_toml_strings() -> None:
    with pytest.raises(ValueError, match=r"ShieldConfig\.risk\.shape must be a number"):
        ShieldConfig.from_dict({"risk": {"shape": "2"}})
    # An int where a float belongs is a number, not a coercion.
    assert ShieldConfig.from_dict({"dt_s": 1, "risk": {"shape": 2}}).risk.shape == 2


#: Physically implausible magnitudes: (config, field, value, what the message says).
IMPLAUSIBLE: list[tuple[type, str, Any, str]] = [
    (DemandConfig, "av_share", 30.0, r"in \[0, 1\]"),
    (DemandConfig, "truck_share", -0.1, r"in \[0, 1\]"),
    (DemandConfig, "av_share", float("nan"), r"in \[0, 1\]"),
    (DemandConfig, "duration_s", -5.0, r"in \(0, 604800\]"),
    (DemandConfig, "duration_s", 1e9, r"in \(0, 604800\]"),
    (DemandConfig, "duration_s", float("inf"), r"in \(0, 604800\]"),
    (DemandConfig, "n_profiles", 0, r"in \[1, 100\]"),
    (DemandConfig, "demand", "extreme", r"one of \('low', 'medium', 'heavy'\)"),
    (Budget, "total_env_steps", 0, r"in \[1, 1000000000\]"),
    (Budget, "total_env_steps", 10**12, r"in \[1, 1000000000\]"),
    (Budget, "eval_episodes", 10**6, r"in \[1, 10000\]"),
    (Budget, "n_workers", 0, r"in \[1, 1024\]"),
    (Budget, "episode_s", 0.0, r"in \(0, 86400\]"),
    (Budget, "episode_s", 3600.0 * 48, r"in \(0, 86400\]"),
    (Budget, "episode_s", float("nan"), r"in \(0, 86400\]"),
    (Budget, "av_share", 0.0, r"in \(0, 1\]"),
    (Budget, "av_share", 1.5, r"in \(0, 1\]"),
    (Profile, "seeds", 0, r"in \[1, 1000\]"),
    (Profile, "seeds", 10**6, r"in \[1, 1000\]"),
]


@pytest.mark.parametrize(("cls", "name", "value", "message"), IMPLAUSIBLE,
                         ids=lambda p: getattr(p, "__name__", repr(p)))
def test_implausible_magnitude_is_rejected_with_its_range(
    cls: type, name: str, value: Any, message: str
) -> None:
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{name} must be {message}"):
        cls(**{**_required(cls), name: value})


def test_range_edges_are_accepted() -> None:
    DemandConfig(av_share=0.0, truck_share=1.0, duration_s=7 * 24 * 3600.0, n_profiles=100)
    DemandConfig(av_share=1.0, truck_share=0.0, duration_s=0.1, n_profiles=1)
    Budget(total_env_steps=10**9, eval_every_steps=1, eval_episodes=10_000, episode_s=86_400.0,
           n_workers=1024, av_share=1.0)
    Profile(**{**_required(Profile), "seeds": 1000})

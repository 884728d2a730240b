"""Configurations that skip the shield's validators: for verification only.

``ShieldConfig`` and ``RiskSchedule`` reject values that break the guarantees (a standstill
gap of 0 m, a decay rate above 1, ...). To show that the verifier catches exactly those
breaks, and to replay its counterexamples through the real ``Shield``, it needs such
configurations anyway; :func:`unchecked_config` builds them without running
``__post_init__``. Never use one to drive vehicles: nothing about it is guaranteed, which
is what ``rarl-safe verify`` will tell you.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from rarl_safe.shield.config import RiskSchedule, SensingBounds, ShieldConfig


def _unvalidated(cls: type, values: Mapping[str, Any]) -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(
            f"{cls.__name__}: unknown key(s) {unknown}; valid keys are {sorted(fields)}"
        )
    obj: Any = object.__new__(cls)
    for name, f in fields.items():
        if name in values:
            value = values[name]
            value = tuple(value) if isinstance(value, list) else value
        elif f.default is not dataclasses.MISSING:
            value = f.default
        else:
            assert f.default_factory is not dataclasses.MISSING
            value = f.default_factory()
        object.__setattr__(obj, name, value)  # frozen dataclass: bypass __setattr__ too
    return obj


def unchecked_risk_schedule(**values: Any) -> RiskSchedule:
    """A ``RiskSchedule`` with these fields (defaults elsewhere), validators NOT run."""
    schedule: RiskSchedule = _unvalidated(RiskSchedule, values)
    return schedule


def unchecked_config(**values: Any) -> ShieldConfig:
    """A ``ShieldConfig`` with these fields, validators NOT run (verification only).

    ``risk`` may be a ``RiskSchedule`` or a mapping of its fields (built unchecked too), and
    ``sensing`` a ``SensingBounds`` or a mapping of its fields.
    """
    risk = values.get("risk")
    if isinstance(risk, Mapping):
        values = {**values, "risk": unchecked_risk_schedule(**risk)}
    sensing = values.get("sensing")
    if isinstance(sensing, Mapping):  # sensing bounds, unchecked too
        values = {**values, "sensing": _unvalidated(SensingBounds, sensing)}
    config: ShieldConfig = _unvalidated(ShieldConfig, values)
    return config

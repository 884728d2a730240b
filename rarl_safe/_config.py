"""Shared helpers for typed configuration dataclasses.

Configs are frozen dataclasses with a docstring per field; building one from a
mapping (a TOML/JSON file, a CLI override) rejects unknown keys with the list of
valid ones, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, TypeVar

ConfigT = TypeVar("ConfigT")


def config_from_dict(cls: type[ConfigT], values: Mapping[str, Any], *, where: str = "") -> ConfigT:
    """Build the dataclass ``cls`` from ``values``, rejecting unknown keys.

    Nested dataclass fields accept a mapping and are built recursively.
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    label = where or cls.__name__
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(f"{label}: unknown key(s) {unknown}; valid keys are {sorted(fields)}")
    kwargs: dict[str, Any] = {}
    for name, value in values.items():
        field_type = fields[name].type
        nested = _nested_dataclass(cls, name, field_type)
        if nested is not None and isinstance(value, Mapping):
            kwargs[name] = config_from_dict(nested, value, where=f"{label}.{name}")
        elif isinstance(value, list):
            kwargs[name] = tuple(value)
        else:
            kwargs[name] = value
    return cls(**kwargs)


def config_to_dict(config: Any) -> dict[str, Any]:
    """Plain-data form of a config dataclass (tuples become lists), for JSON."""
    out = dataclasses.asdict(config)
    return _lists(out)


def _lists(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _lists(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_lists(v) for v in value]
    return value


def _nested_dataclass(cls: type, name: str, field_type: Any) -> type | None:
    import typing

    hints = typing.get_type_hints(cls)
    hinted = hints.get(name, field_type)
    return hinted if isinstance(hinted, type) and dataclasses.is_dataclass(hinted) else None

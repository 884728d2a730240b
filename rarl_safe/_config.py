"""Shared helpers for typed configuration dataclasses.

Configs are frozen dataclasses with a docstring per field; building one from a
mapping (a TOML/JSON file, a CLI override) rejects unknown keys with the list of
valid ones, so a typo never silently falls back to a default, and every value must have
its field's type: a string or a bool where a number belongs, a number where a bool
belongs, is an error naming the field, never coerced (:func:`type_problem`).
"""

from __future__ import annotations

import dataclasses
import numbers
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np

ConfigT = TypeVar("ConfigT")


class ConfigTypeError(TypeError, ValueError):
    """A configuration value of the wrong type (a ValueError too, so a command reports it as
    bad input, exit 2, like every other invalid setting)."""


def _is_bool(value: Any) -> bool:
    return isinstance(value, bool | np.bool_)


def _is_int(value: Any) -> bool:
    return isinstance(value, int | np.integer) and not _is_bool(value)


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not _is_bool(value)


def _describe(value: Any) -> str:
    return f"{value!r} ({type(value).__name__})"


def type_problem(hint: Any, value: Any) -> str | None:
    """Why ``value`` does not have the type ``hint`` (e.g. ``"must be a number (float), got
    '0.1' (str)"``), or None when it does.

    Strict: ``float`` takes an int or a float but no bool and no string, ``int`` no bool and no
    float, ``bool`` only a bool; ``tuple[X, ...]`` and ``tuple[X, Y]`` a tuple (or list) of
    such items; ``X | None`` either; a dataclass an instance of it; a ``Literal`` one of its
    values; ``Mapping[K, V]`` (or ``dict[K, V]``) a mapping of such keys and values. Other
    annotations (``Any``, callables, paths) are not checked.
    """
    origin = typing.get_origin(hint)
    if hint is Any:
        return None
    if hint is type(None):
        return None if value is None else f"must be None, got {_describe(value)}"
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(hint)
        if any(type_problem(option, value) is None for option in options):
            return None
        names = " or ".join(_hint_name(option) for option in options)
        return f"must be {names}, got {_describe(value)}"
    if origin is typing.Literal:
        allowed = typing.get_args(hint)
        return None if value in allowed else f"must be one of {allowed}, got {_describe(value)}"
    if origin is tuple:
        return _tuple_problem(typing.get_args(hint), value)
    if origin in (Mapping, dict):
        return _mapping_problem(typing.get_args(hint), value)
    if hint is float:
        return None if _is_real(value) else f"must be a number (float), got {_describe(value)}"
    if hint is int:
        return None if _is_int(value) else f"must be an integer (int), got {_describe(value)}"
    if hint is bool:
        return None if _is_bool(value) else f"must be true or false (bool), got {_describe(value)}"
    if hint is str:
        return None if isinstance(value, str) else f"must be a string, got {_describe(value)}"
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        ok = isinstance(value, hint)
        return None if ok else f"must be a {hint.__name__}, got {_describe(value)}"
    return None


def _hint_name(hint: Any) -> str:
    if hint is type(None):
        return "None"
    if hint is float:
        return "a number (float)"
    if hint is int:
        return "an integer (int)"
    if hint is bool:
        return "true or false (bool)"
    return getattr(hint, "__name__", None) or str(hint)


def _tuple_problem(args: tuple[Any, ...], value: Any) -> str | None:
    if not isinstance(value, tuple | list):
        return f"must be a list of values, got {_describe(value)}"
    if len(args) == 2 and args[1] is Ellipsis:
        item_hints = [args[0]] * len(value)
    elif args and len(value) != len(args):
        return f"must have {len(args)} values, got {len(value)}: {value!r}"
    else:
        item_hints = list(args) or [Any] * len(value)
    for k, (item_hint, item) in enumerate(zip(item_hints, value, strict=True)):
        problem = type_problem(item_hint, item)
        if problem:
            return f"[{k}] {problem}"
    return None


def _mapping_problem(args: tuple[Any, ...], value: Any) -> str | None:
    if not isinstance(value, Mapping):
        return f"must be a table (mapping), got {_describe(value)}"
    key_hint, value_hint = args if len(args) == 2 else (Any, Any)
    for key, item in value.items():
        problem = type_problem(key_hint, key)
        if problem:
            return f"key {key!r} {problem}"
        problem = type_problem(value_hint, item)
        if problem:
            return f"[{key!r}] {problem}"
    return None


_HINTS: dict[type, dict[str, Any]] = {}


def _hints(cls: type) -> dict[str, Any]:
    """The resolved annotations of ``cls`` (cached: configs are built in loops too)."""
    if cls not in _HINTS:
        _HINTS[cls] = typing.get_type_hints(cls)
    return _HINTS[cls]


def check_field_types(obj: Any) -> None:
    """Raise :class:`ConfigTypeError` naming the first field of the dataclass instance ``obj``
    whose value does not have the field's annotated type (see :func:`type_problem`)."""
    hints = _hints(type(obj))
    for f in dataclasses.fields(obj):
        problem = type_problem(hints.get(f.name, Any), getattr(obj, f.name))
        if problem:
            raise ConfigTypeError(f"{type(obj).__name__}.{f.name} {problem}")


def config_from_dict(cls: type[ConfigT], values: Mapping[str, Any], *, where: str = "") -> ConfigT:
    """Build the dataclass ``cls`` from ``values``, rejecting unknown keys.

    Nested dataclass fields accept a mapping and are built recursively. Every value must
    have its field's type (:func:`type_problem`): :class:`ConfigTypeError` names the field.
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    label = where or cls.__name__
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ValueError(f"{label}: unknown key(s) {unknown}; valid keys are {sorted(fields)}")
    hints = _hints(cls)
    kwargs: dict[str, Any] = {}
    for name, value in values.items():
        nested = _nested_dataclass(cls, name, fields[name].type)
        if nested is not None and isinstance(value, Mapping):
            kwargs[name] = config_from_dict(nested, value, where=f"{label}.{name}")
            continue
        value = tuple(value) if isinstance(value, list) else value
        problem = type_problem(hints.get(name, Any), value)
        if problem:
            raise ConfigTypeError(f"{label}.{name} {problem}")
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
    hints = _hints(cls)
    hinted = hints.get(name, field_type)
    return hinted if isinstance(hinted, type) and dataclasses.is_dataclass(hinted) else None

"""A small strict type check for the typed configs of ``scenarios`` (which imports nothing from
rarl_safe, so it cannot share rarl_safe's): a string or a bool where a number belongs, a float
where an integer belongs, is an error naming the field, never coerced."""

from __future__ import annotations

import dataclasses
import numbers
import typing
from typing import Any


class FieldTypeError(TypeError, ValueError):
    """A config value of the wrong type (a ValueError too: bad input, like an invalid value)."""


def _problem(hint: Any, value: Any) -> str | None:
    boolean = isinstance(value, bool) or type(value).__name__ == "bool_"
    if hint is float:
        ok = isinstance(value, numbers.Real) and not boolean
        return None if ok else "a number (float)"
    if hint is int:
        ok = isinstance(value, numbers.Integral) and not boolean
        return None if ok else "an integer (int)"
    if hint is bool:
        return None if boolean else "true or false (bool)"
    if hint is str:
        return None if isinstance(value, str) else "a string"
    raise TypeError(f"no strict check for the annotation {hint!r}")


def check_field_types(obj: Any) -> None:
    """Raise :class:`FieldTypeError` naming the first field of the dataclass instance ``obj``
    whose value does not have the field's annotated type (float, int, bool or str)."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        expected = _problem(hints[f.name], value)
        if expected:
            raise FieldTypeError(f"{type(obj).__name__}.{f.name} must be {expected}, got "
                                 f"{value!r} ({type(value).__name__})")

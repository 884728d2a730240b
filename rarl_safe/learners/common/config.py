"""Method configs: defaults in ``rarl_safe/learners/configs/<method>.toml`` (under version
control, shipped as package data), overrides from a mapping; unknown keys are rejected with
the list of valid ones (:func:`rarl_safe._config.config_from_dict`)."""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from rarl_safe._config import config_from_dict, config_to_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ConfigT = TypeVar("ConfigT")
CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


def config_path(method: str) -> Path:
    return CONFIG_DIR / f"{method}.toml"


def read_toml(path: Path) -> dict[str, Any]:
    with path.open("rb") as fh:
        return tomllib.load(fh)


def load_config(cls: type[ConfigT], method: str,
                overrides: Mapping[str, Any] | None = None) -> ConfigT:
    """The shipped defaults of ``method`` with ``overrides`` applied (nested tables merge
    key by key)."""
    path = config_path(method)
    if not path.exists():
        raise FileNotFoundError(f"no shipped config for method {method!r}: {path}")
    values = merge(read_toml(path), dict(overrides or {}))
    config = config_from_dict(cls, values, where=f"{method} config")
    check_numbers(config, f"{method} config")
    return config


def check_numbers(config: Any, where: str) -> None:
    """Every float field (nested configs included) finite, every learning rate (a field named
    ``lr`` or ``lr_*``) positive: a NaN or infinite step size poisons every weight at the
    first update."""
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        name = f"{where}: {f.name}"
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            check_numbers(value, f"{where}: {f.name}")
        elif isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{name} = {value!r} is not a finite number")
        if (f.name == "lr" or f.name.startswith("lr_")) and isinstance(value, int | float) \
                and not value > 0:
            raise ValueError(f"{name} = {value!r}: a learning rate must be > 0")


def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


__all__ = ["CONFIG_DIR", "config_from_dict", "config_path", "config_to_dict", "load_config",
           "merge", "read_toml"]

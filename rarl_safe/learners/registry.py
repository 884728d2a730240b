"""Method id -> module path; modules are imported lazily (only when a method is used).

Each module exposes ``ALGORITHM`` (an :class:`rarl_safe.learners.base.Algorithm` subclass)
and ``CONFIG`` (its frozen config dataclass); see :mod:`rarl_safe.learners.base`.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

#: Contract C2: the method ids, in this order.
METHODS: tuple[str, ...] = ("drarl", "rarl-ac", "mappo-l", "macpo", "biac", "mappo")

MODULES: dict[str, str] = {
    "drarl": "rarl_safe.learners.rarl.drarl",
    "rarl-ac": "rarl_safe.learners.rarl.rarl_ac",
    "mappo-l": "rarl_safe.learners.mappo_lagrangian",
    "macpo": "rarl_safe.learners.macpo",
    "biac": "rarl_safe.learners.biac",
    "mappo": "rarl_safe.learners.mappo",
}


def method_module(method: str) -> ModuleType:
    """The module of ``method`` (ValueError naming the valid ids for an unknown one)."""
    path = MODULES.get(method)
    if path is None:
        raise ValueError(f"unknown method {method!r}; valid methods are {list(METHODS)}")
    module = importlib.import_module(path)
    for name in ("ALGORITHM", "CONFIG"):
        if not hasattr(module, name):
            raise RuntimeError(f"learner module {path} does not define {name}")
    return module


def algorithm_class(method: str) -> Any:
    return method_module(method).ALGORITHM


def config_class(method: str) -> Any:
    return method_module(method).CONFIG

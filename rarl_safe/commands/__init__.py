"""Subcommands of ``rarl-safe``, one module each, discovered at start-up.

A command module defines ``register(subparsers)`` that adds its parser and sets
``handler`` (a function ``argparse.Namespace -> int`` exit status) with
``set_defaults``. Keep the module light: import heavy dependencies inside the
handler, so that ``rarl-safe --help`` stays fast. Modules are registered in
alphabetical order of their names; a name starting with ``_`` is skipped.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
from typing import Any


def register_all(subparsers: argparse._SubParsersAction[Any]) -> None:
    """Import every command module of this package and let it add its parser."""
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is None:
            raise RuntimeError(f"command module {module.__name__} has no register(subparsers)")
        register(subparsers)

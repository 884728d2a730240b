"""Backend registry: names -> lazily imported backend classes, with honest availability.

Nothing here imports a solver library at module import time. A backend's libraries
are imported only when it is probed (:func:`available_backends`) or constructed
(:func:`make_solver`). A library that is installed but fails to import is reported
as ``"broken"`` with the original error, never silently treated as missing.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass
from typing import Any, Literal

from solvers.base import QPSolver

BackendStatus = Literal["available", "missing", "broken"]


class BackendUnavailableError(ImportError):
    """A known backend cannot be used: its package is missing or fails to import."""


@dataclass(frozen=True)
class BackendInfo:
    """Availability of one backend, as reported by :func:`available_backends`."""

    name: str
    status: BackendStatus
    detail: str


@dataclass(frozen=True)
class BackendSpec:
    """Registry entry.

    Attributes:
        module: module holding the backend class (imported only when constructed).
        cls_name: name of the :class:`QPSolver` subclass in ``module``.
        requires: top-level library modules the backend needs, probed in order.
        pip: what to ``pip install`` when a requirement is missing.
    """

    module: str
    cls_name: str
    requires: tuple[str, ...]
    pip: str


_REGISTRY: dict[str, BackendSpec] = {
    "osqp": BackendSpec("solvers.backends.osqp_", "OSQPSolver", ("osqp",), "osqp>=1.0"),
    "clarabel": BackendSpec(
        "solvers.backends.clarabel_", "ClarabelSolver", ("qpsolvers", "clarabel"),
        "qpsolvers[clarabel]",
    ),
    "piqp": BackendSpec(
        "solvers.backends.piqp_", "PIQPSolver", ("qpsolvers", "piqp"), "qpsolvers[piqp]"
    ),
    "proxqp": BackendSpec(
        "solvers.backends.proxqp_", "ProxQPSolver", ("qpsolvers", "proxsuite"),
        "qpsolvers[proxqp]",
    ),
    "daqp": BackendSpec(
        "solvers.backends.daqp_", "DAQPSolver", ("qpsolvers", "daqp"), "qpsolvers[daqp]"
    ),
    "cvxpy": BackendSpec(
        "solvers.backends.cvxpy_", "CvxpySolver", ("cvxpy", "clarabel"), "cvxpy clarabel"
    ),
}


def known_backends() -> list[str]:
    """Every registered backend name, installed or not."""
    return list(_REGISTRY)


def _probe(name: str, spec: BackendSpec) -> tuple[BackendInfo, BaseException | None]:
    """Find and import each requirement of ``spec``; return its info and any import error."""
    for mod in spec.requires:
        try:
            found = importlib.util.find_spec(mod) is not None
        except (ImportError, ValueError) as exc:  # broken parent package / bad __spec__
            return BackendInfo(name, "broken", f"finding {mod!r} failed: {exc!r}"), exc
        if not found:
            return BackendInfo(name, "missing", f"{mod!r} is not installed; "
                               f"pip install {spec.pip}"), None
    for mod in spec.requires:
        try:
            importlib.import_module(mod)
        except Exception as exc:  # any failure of an installed package counts as broken
            return BackendInfo(name, "broken", f"{mod!r} is installed but importing it "
                               f"failed: {type(exc).__name__}: {exc}"), exc
    return BackendInfo(name, "available", f"requires {', '.join(spec.requires)}"), None


def available_backends() -> dict[str, BackendInfo]:
    """Probe every known backend: ``available``, ``missing`` (not installed) or ``broken``."""
    return {name: _probe(name, spec)[0] for name, spec in _REGISTRY.items()}


def make_solver(name: str, **settings: Any) -> QPSolver:
    """Construct the backend registered as ``name`` with backend ``settings``.

    Raises:
        ValueError: ``name`` is unknown (the message lists every known name and its
            availability), or a setting is unknown to the backend.
        BackendUnavailableError: the backend's package is missing (with a pip hint) or
            installed but fails to import (raised from the original error).
    """
    spec = _REGISTRY.get(name)
    if spec is None:
        listing = ", ".join(f"{n} ({info.status})" for n, info in available_backends().items())
        raise ValueError(f"unknown QP backend {name!r}; known backends: {listing}")
    info, error = _probe(name, spec)
    if info.status == "missing":
        raise BackendUnavailableError(f"QP backend {name!r} is not available: {info.detail}")
    if info.status == "broken":
        raise BackendUnavailableError(
            f"QP backend {name!r} is broken: {info.detail}"
        ) from error
    try:
        module = importlib.import_module(spec.module)
    except Exception as exc:
        raise BackendUnavailableError(
            f"QP backend {name!r}: importing {spec.module} failed: {type(exc).__name__}: {exc}"
        ) from exc
    cls = getattr(module, spec.cls_name)
    if not (isinstance(cls, type) and issubclass(cls, QPSolver)):
        raise TypeError(f"registry entry {name!r} does not name a QPSolver subclass")
    return cls(**settings)

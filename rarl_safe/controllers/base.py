"""The controller interface of ``rarl-safe shield`` and the checks on what controllers return.

A controller proposes, every step, an acceleration and a lane change for each controlled
vehicle of the bridge scene (:class:`scenarios.sumo.scene.Scene`); the runner clips the
acceleration to the actuation interval (as the environment does) and passes both through the
shield. Built-in controllers are classes with ``reset(world, rng)`` (called once when the
world has started) and ``__call__(scene)``; a user's controller is any Python callable named
``module:function`` with the signature of :data:`UserController`.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from scenarios.sumo.scene import Scene as BridgeScene
from scenarios.sumo.world import World

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Proposal = tuple[FloatArray, IntArray]

#: A user controller: ``fn(scene, rng) -> accel`` or ``-> (accel, lane_change)``, where
#: ``scene`` is the bridge scene of this step (``scene.controlled`` marks the vehicles to
#: drive, ``scene.ids`` names them), ``rng`` the run's seeded generator (the only randomness
#: a controller should use), ``accel`` an (N,) array of accelerations [m/s²] and
#: ``lane_change`` an (N,) array in {-1 right, 0 keep, +1 left}, N = ``scene.n``. Entries of
#: uncontrolled vehicles are ignored (any value, NaN included); controlled ones must be finite.
UserController = Callable[[BridgeScene, np.random.Generator], Any]


class ControllerError(ValueError):
    """A controller name that does not resolve, or a proposal of the wrong shape or value."""


class Controller(Protocol):
    """What the runner drives the controlled vehicles with."""

    name: str
    """The name given on the command line (shown in messages and results)."""

    def reset(self, world: World, rng: np.random.Generator) -> None:
        """A new run: ``world`` has started; ``rng`` is the run's generator."""
        ...

    def __call__(self, scene: BridgeScene) -> Proposal:
        """(N,) accelerations [m/s²] and (N,) lane changes for the vehicles of ``scene``."""
        ...


def check_proposal(name: str, scene: BridgeScene, got: Any) -> Proposal:
    """Validate a controller's answer; a :class:`ControllerError` names what is wrong."""
    n = scene.n
    if isinstance(got, tuple):
        if len(got) != 2:
            raise ControllerError(f"controller {name!r} returned a tuple of {len(got)} items; "
                                  "expected accel or (accel, lane_change)")
        raw_accel, raw_lc = got
    else:
        raw_accel, raw_lc = got, None
    try:
        accel = np.asarray(raw_accel, dtype=float)
    except (TypeError, ValueError) as err:
        raise ControllerError(f"controller {name!r} returned accelerations that are not "
                              f"numbers ({type(raw_accel).__name__}): {err}") from err
    if accel.shape != (n,):
        raise ControllerError(f"controller {name!r} returned accelerations of shape "
                              f"{accel.shape}; expected ({n},), one per vehicle of the scene "
                              "(scene.n)")
    ctrl = np.asarray(scene.controlled, dtype=bool)
    bad = ctrl & ~np.isfinite(accel)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ControllerError(f"controller {name!r} returned acceleration {accel[i]} for "
                              f"controlled vehicle {scene.ids[i]!r} (index {i}) at "
                              f"t={scene.time_s:.1f} s; controlled entries must be finite")
    if raw_lc is None:
        return np.where(ctrl, accel, 0.0), np.zeros(n, dtype=np.int64)
    try:
        lc_f = np.asarray(raw_lc, dtype=float)
    except (TypeError, ValueError) as err:
        raise ControllerError(f"controller {name!r} returned lane changes that are not "
                              f"numbers: {err}") from err
    if lc_f.shape != (n,):
        raise ControllerError(f"controller {name!r} returned lane changes of shape "
                              f"{lc_f.shape}; expected ({n},)")
    bad = ctrl & ~np.isin(lc_f, (-1.0, 0.0, 1.0))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ControllerError(f"controller {name!r} returned lane change {lc_f[i]} for "
                              f"controlled vehicle {scene.ids[i]!r} (index {i}); expected "
                              "-1 (right), 0 (keep) or +1 (left)")
    lc = np.where(ctrl, lc_f, 0.0).astype(np.int64)
    return np.where(ctrl, accel, 0.0), lc


class CallableController:
    """A user function ``module:function`` (signature :data:`UserController`)."""

    def __init__(self, name: str, fn: UserController) -> None:
        self.name = name
        self.fn = fn
        self._rng = np.random.default_rng(0)

    def reset(self, world: World, rng: np.random.Generator) -> None:
        self._rng = rng

    def __call__(self, scene: BridgeScene) -> Proposal:
        return check_proposal(self.name, scene, self.fn(scene, self._rng))


def _import(module_name: str) -> Any:
    """Import a module; a module not found is looked for in the current directory too (the
    ``rarl-safe`` script does not put it on ``sys.path``, ``python -m`` does)."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        cwd = os.getcwd()
        if err.name != module_name.partition(".")[0] or cwd in sys.path:
            raise
        sys.path.append(cwd)
        return importlib.import_module(module_name)


def load_callable(spec: str) -> UserController:
    """Import ``module:function`` (the function may be a dotted attribute path); the module
    is found on ``sys.path`` or in the current directory."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ControllerError(f"controller {spec!r}: a user controller is given as "
                              "module:function, e.g. my_pkg.policies:drive")
    try:
        obj: Any = _import(module_name)
    except ImportError as err:
        raise ControllerError(f"controller {spec!r}: cannot import module {module_name!r}: "
                              f"{err}") from err
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ControllerError(f"controller {spec!r}: {module_name!r} has no attribute "
                                  f"{attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ControllerError(f"controller {spec!r}: {attr!r} is a "
                              f"{type(obj).__name__}, not a callable")
    fn: UserController = obj
    return fn

"""A controller with a time limit per call, and its errors as :class:`ControllerError`.

``rarl-safe shield --controller-timeout S`` wraps the controller in :class:`GuardedController`:
a call (``reset`` or a step) that runs longer than ``S`` seconds is stopped with a
:class:`ControllerError` naming the controller, the call and the step, and an exception raised
by the controller's own code (a user's ``module:function``) becomes one naming it too, instead
of a traceback out of the runner.

The limit is a ``SIGALRM`` timer (``signal.setitimer``), so it works in the main thread of a
POSIX process (the ``rarl-safe`` command) and interrupts Python code, ``time.sleep`` and
blocking I/O; a single long call into C that holds the GIL ends when that call returns. Off
the main thread, or where ``SIGALRM`` does not exist, the limit cannot be enforced and
:class:`GuardedController` says so at construction.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import numpy as np

from rarl_safe.controllers.base import Controller, ControllerError, Proposal
from scenarios.sumo.scene import Scene as BridgeScene
from scenarios.sumo.world import World

T = TypeVar("T")


class _Expired(BaseException):
    """Raised by the alarm inside the controller's code (a BaseException, so that a
    controller's own ``except Exception`` cannot swallow it)."""


class GuardedController:
    """``inner`` with at most ``timeout_s`` seconds per call (None: no limit)."""

    def __init__(self, inner: Controller, timeout_s: float | None) -> None:
        if timeout_s is not None:
            if not timeout_s > 0.0 or timeout_s == float("inf"):
                raise ControllerError(f"--controller-timeout must be a finite number of "
                                      f"seconds > 0, got {timeout_s}")
            if not hasattr(signal, "setitimer") \
                    or threading.current_thread() is not threading.main_thread():
                raise ControllerError("--controller-timeout needs the main thread of a POSIX "
                                      "process (it uses SIGALRM)")
        self.inner, self.timeout_s = inner, timeout_s
        self.name = inner.name
        self.step = 0

    @contextmanager
    def _limit(self, what: str) -> Iterator[None]:
        if self.timeout_s is None:
            yield
            return

        armed = [True]

        def expire(_signum: int, _frame: Any) -> None:
            if armed[0]:  # not once the call has returned
                raise _Expired

        previous = signal.signal(signal.SIGALRM, expire)
        signal.setitimer(signal.ITIMER_REAL, self.timeout_s)
        try:
            yield
            armed[0] = False
        except _Expired:
            raise ControllerError(f"controller {self.name!r}: {what} took longer than "
                                  f"--controller-timeout {self.timeout_s:g} s; stopped") from None
        finally:
            armed[0] = False
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, previous)

    def _call(self, what: str, fn: Callable[[], T]) -> T:
        with self._limit(what):
            try:
                return fn()
            except (ControllerError, KeyboardInterrupt, _Expired):
                raise
            except Exception as err:  # the controller's own code failed: name it
                raise ControllerError(f"controller {self.name!r}: {what} raised "
                                      f"{type(err).__name__}: {err}") from err

    def reset(self, world: World, rng: np.random.Generator) -> None:
        self.step = 0
        self._call("reset", lambda: self.inner.reset(world, rng))

    def __call__(self, scene: BridgeScene) -> Proposal:
        what = f"the call at step {self.step} (t = {scene.time_s:.1f} s)"
        self.step += 1
        return self._call(what, lambda: self.inner(scene))

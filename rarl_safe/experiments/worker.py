"""What runs inside one sweep task: a fresh process that trains exactly one run.

Every run gets its own process (multiprocessing ``spawn`` for ``--backend local``, a Ray worker
with ``max_calls=1`` for ``--backend ray``): libsumo is a singleton per process, a crash inside
SUMO or torch then takes down only that run, and nothing (RNG state, torch threads, open
worlds) leaks from one run into the next. The process's stdout and stderr (file descriptors,
so SUMO's C++ messages too) go to ``runs/<run-id>/worker.log`` instead of the sweep's
progress display.
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

LOG_NAME = "worker.log"
RESULT_NAME = "result.json"
_PR_SET_PDEATHSIG = 1
_PROGRESS_EVERY_S = 0.5


def load_learner(module_name: str) -> tuple[type, Callable[..., dict[str, Any]]]:
    """``(RunSpec, train_run)`` of the learner module (contract C2)."""
    module = importlib.import_module(module_name)
    try:
        return module.RunSpec, module.train_run
    except AttributeError as err:
        raise ImportError(
            f"learner module {module_name!r} must define RunSpec and train_run (contract C2)"
        ) from err


def _die_with_parent() -> None:
    # A sweep killed with SIGKILL cannot stop its children; without this they would keep
    # training (and could race a restarted sweep on the same run directory). Linux only;
    # elsewhere the parent-pid check in the progress callback still catches it.
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


def _redirect_output(run_dir: Path) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    log_fd = os.open(run_dir / LOG_NAME, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(log_fd, 1)
    os.dup2(log_fd, 2)
    os.close(log_fd)


def _limit_threads(n_threads: int) -> None:
    # One run per core: torch's default (a thread per core in every run) oversubscribes the
    # machine when runs share it, and the learners' small networks gain nothing from threads.
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(n_threads)


def _enter_sweep_dir(run_dir: Path) -> Path:
    # A run's RunSpec.init (its warm-start policy) is relative to the sweep directory
    # (experiments.stages), so that run ids name no path of this machine: work from there.
    path = run_dir.resolve()
    os.chdir(path.parents[1])
    return path


def _terminate(signum: int, _frame: Any) -> None:
    # SystemExit unwinds train_run's finally blocks (SUMO closed, rollout workers stopped).
    raise SystemExit(128 + signum)


def child_main(
    learner_module: str, spec: Any, run_dir: str, messages: Any, attempt: int, parent: int
) -> None:
    """Entry point of a local worker process: train one run, report through ``messages``.

    Messages are tuples ``(kind, run_id, payload)`` with kind ``"progress"`` (payload
    ``(env_steps, total_env_steps)``) or ``"error"`` (payload: the traceback text). Success is
    not a message: the parent checks for ``result.json`` after the process exits. ``parent``
    is the sweep's pid: the child stops when it is gone.
    """
    signal.signal(signal.SIGTERM, _terminate)
    # The sweep blocks SIGTERM while it starts a child, and the mask is inherited.
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
    _die_with_parent()
    if os.getppid() != parent:  # the sweep died before the death signal was armed
        os._exit(1)
    path = _enter_sweep_dir(Path(run_dir))
    _redirect_output(path)
    run_id = spec.run_id()
    print(f"=== {time.strftime('%Y-%m-%dT%H:%M:%S')} run {run_id}, attempt {attempt}", flush=True)
    last = 0.0

    def progress(info: dict[str, Any]) -> None:
        nonlocal last
        if os.getppid() != parent:
            raise SystemExit("sweep process is gone")
        now = time.monotonic()
        if now - last >= _PROGRESS_EVERY_S:
            last = now
            messages.put(("progress", run_id, (info["env_steps"], info["total_env_steps"])))

    try:
        _, train_run = load_learner(learner_module)
        _limit_threads(max(1, int(spec.n_workers)))
        train_run(spec, path, resume=True, progress=progress)
    except BaseException:
        text = traceback.format_exc()
        print(text, file=sys.stderr, flush=True)
        messages.put(("error", run_id, text))
        # os._exit skips the queue's feeder thread: flush it first or the message is lost.
        messages.close()
        messages.join_thread()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(1)


def ray_entry(learner_module: str, spec: Any, run_dir: str, attempt: int) -> dict[str, Any]:
    """Body of the Ray task: train one run in this (fresh) worker and return its result."""
    path = _enter_sweep_dir(Path(run_dir))
    _redirect_output(path)
    print(f"=== {time.strftime('%Y-%m-%dT%H:%M:%S')} run {spec.run_id()}, attempt {attempt} (ray)")
    _, train_run = load_learner(learner_module)
    _limit_threads(max(1, int(spec.n_workers)))
    try:
        return train_run(spec, path, resume=True, progress=None)
    except BaseException:
        traceback.print_exc()
        raise

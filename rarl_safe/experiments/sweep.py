"""Run a grid of independent training runs, locally or on Ray, with resume and retries.

Layout under the output directory ``DIR``:

* ``DIR/runs/<run-id>/``: whatever ``train_run`` writes (checkpoints, ``train_log.csv``,
  TensorBoard, and at the very end ``result.json``), plus ``worker.log`` (the task's output).
* ``DIR/sweep.json``: the grid of the last invocation (run ids, specs, backend).
* ``DIR/failures.json``: runs that failed after all their attempts, with every error.
* ``DIR/summary.json``: counts and wall time of the last invocation.

Resume: a run whose ``result.json`` exists is finished and skipped (``train_run`` writes it
atomically and only at the end, so its presence means done); any other run is started and
``train_run(resume=True)`` continues from its last checkpoint. A failed attempt is retried
(``retries`` times, default 1); a run that still fails is listed in ``failures.json``, in the
summary and in the report, never dropped silently.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import queue
import signal
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rarl_safe.experiments._io import UnreadableFile, read_json, write_json_atomic
from rarl_safe.experiments.progress import SweepProgress
from rarl_safe.experiments.worker import RESULT_NAME, child_main, load_learner, ray_entry

LEARNER_MODULE = "rarl_safe.learners.run"
#: RunSpec fields that must agree across all runs of one output directory.
BUDGET_FIELDS = ("total_env_steps", "eval_every_steps", "eval_episodes", "episode_s", "av_share")
_POLL_S = 0.2
_STOP_GRACE_S = 10.0


@dataclass(frozen=True)
class SweepOptions:
    """How to execute a sweep."""

    backend: str = "local"
    """``"local"`` (worker processes on this machine) or ``"ray"``."""
    address: str | None = None
    """Ray cluster address (``ray.init(address=...)``); None starts a local Ray."""
    max_cpus: int | None = None
    """CPU cores the local backend may fill (each run takes its ``n_workers``); None = all."""
    retries: int = 1
    """Extra attempts for a failed run before it is reported as failed."""
    learner_module: str = LEARNER_MODULE
    """Module with ``RunSpec`` and ``train_run`` (contract C2)."""
    progress_every_s: float = 30.0
    """Seconds between plain progress lines when stderr is not a terminal."""

    def __post_init__(self) -> None:
        if self.backend not in ("local", "ray"):
            raise ValueError(f"backend must be 'local' or 'ray', got {self.backend!r}")
        if self.retries < 0:
            raise ValueError(f"retries must be >= 0, got {self.retries}")
        if self.max_cpus is not None and self.max_cpus < 1:
            raise ValueError(f"max_cpus must be >= 1, got {self.max_cpus}")
        if self.address is not None and self.backend != "ray":
            raise ValueError(f"--address {self.address!r} needs --backend ray")


@dataclass
class RunOutcome:
    """What happened to one run in this invocation."""

    run_id: str
    status: str  # "done", "skipped" (finished before), "failed"
    attempts: int = 0
    errors: list[str] = field(default_factory=list)
    wall_s: float = 0.0


@dataclass
class SweepSummary:
    """Result of :func:`run_sweep`."""

    outcomes: dict[str, RunOutcome]
    wall_s: float

    def count(self, status: str) -> int:
        """Number of runs with that status."""
        return sum(1 for o in self.outcomes.values() if o.status == status)

    @property
    def failed(self) -> list[RunOutcome]:
        """Runs that failed after all their attempts."""
        return [o for o in self.outcomes.values() if o.status == "failed"]


def available_cpus() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _check_budgets(runs_dir: Path, specs: Sequence[Any]) -> None:
    # Mixing budgets in one directory would make the tables compare unlike runs.
    # getattr with a default: the stage tasks (experiments.stages) lack some budget fields
    wanted = {f: getattr(specs[0], f, None) for f in BUDGET_FIELDS}
    for spec in specs:
        got = {f: getattr(spec, f, None) for f in BUDGET_FIELDS}
        if got != wanted:
            raise ValueError(f"runs of one sweep must share a budget: {got} != {wanted}")
    for result in sorted(runs_dir.glob(f"*/{RESULT_NAME}")):
        stored = read_result(result)["spec"]
        old = {f: stored.get(f) for f in BUDGET_FIELDS}
        if old != wanted:
            raise ValueError(
                f"{result} was trained with budget {old}, this sweep asks for {wanted}; "
                "use another --out directory for another profile"
            )


def read_result(path: Path) -> dict[str, Any]:
    """A run's ``result.json``; a file that does not parse or lacks the run's ``spec`` is an
    error naming it (delete it to retrain that run): it is never taken as finished."""
    try:
        data = read_json(path)
    except UnreadableFile as err:
        raise ValueError(f"{err}; delete it to train that run again") from None
    if not isinstance(data, dict) or not isinstance(data.get("spec"), dict):
        raise ValueError(f"{path}: not a run result (no 'spec' object); delete it to train that "
                         "run again")
    return data


def run_sweep(
    spec_fields: Sequence[Mapping[str, Any]],
    out_dir: Path,
    options: SweepOptions | None = None,
    *,
    meta: Mapping[str, Any] | None = None,
) -> SweepSummary:
    """Train every run of ``spec_fields`` (``RunSpec`` keyword arguments) into ``out_dir``."""
    options = options or SweepOptions()
    run_spec_cls, _ = load_learner(options.learner_module)
    specs = [run_spec_cls(**dict(f)) for f in spec_fields]
    if not specs:
        raise ValueError("the sweep has no runs")
    ids = [s.run_id() for s in specs]
    if len(set(ids)) != len(ids):
        dupes = sorted({i for i in ids if ids.count(i) > 1})
        raise ValueError(f"duplicate run ids in the grid: {dupes}")
    runs_dir = out_dir / "runs"
    runs_dir.mkdir(parents=True, exist_ok=True)
    _check_budgets(runs_dir, specs)
    write_json_atomic(
        out_dir / "sweep.json",
        {
            **dict(meta or {}),
            "backend": options.backend,
            "learner_module": options.learner_module,
            "runs": [{"run_id": i, "spec": _spec_dict(s)} for i, s in zip(ids, specs, strict=True)],
        },
    )
    outcomes: dict[str, RunOutcome] = {}
    pending = []
    for run_id, spec in zip(ids, specs, strict=True):
        if (runs_dir / run_id / RESULT_NAME).exists():
            outcomes[run_id] = RunOutcome(run_id, "skipped")
        else:
            pending.append(spec)
    start = time.monotonic()
    progress = SweepProgress(
        len(pending), skipped=len(specs) - len(pending), every_s=options.progress_every_s
    )
    try:
        if options.backend == "local":
            _run_local(pending, runs_dir, options, outcomes, progress)
        else:
            _run_ray(pending, runs_dir, options, outcomes, progress)
    finally:
        progress.close()
        ordered = {i: outcomes[i] for i in ids if i in outcomes}  # grid order
        summary = SweepSummary(ordered, time.monotonic() - start)
        _write_summary(out_dir, summary, specs, ids)
    return summary


def _spec_dict(spec: Any) -> dict[str, Any]:
    # Not dataclasses.asdict: it deep-copies, which fails on a read-only mapping proxy.
    out = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)}
    out["config_overrides"] = dict(out.get("config_overrides") or {})
    return out


def _write_summary(
    out_dir: Path, summary: SweepSummary, specs: Sequence[Any], ids: list[str]
) -> None:
    by_id = dict(zip(ids, specs, strict=True))
    failures = [
        {"run_id": o.run_id, "spec": _spec_dict(by_id[o.run_id]), "attempts": o.attempts,
         "errors": o.errors}
        for o in summary.failed
    ]
    write_json_atomic(out_dir / "failures.json", failures)
    interrupted = [o.run_id for o in summary.outcomes.values() if o.status == "interrupted"]
    # Keep the wall times of runs finished by earlier invocations (resume skips them).
    walls: dict[str, float] = {}
    previous = out_dir / "summary.json"
    if previous.exists():
        try:
            walls.update(read_json(previous).get("run_wall_s", {}))
        except (ValueError, AttributeError):
            walls = {}
    walls.update({o.run_id: o.wall_s for o in summary.outcomes.values() if o.wall_s})
    write_json_atomic(
        out_dir / "summary.json",
        {
            "runs": len(ids),
            "done": summary.count("done"),
            "skipped_already_finished": summary.count("skipped"),
            "failed": [o.run_id for o in summary.failed],
            "not_finished": sorted(set(ids) - set(summary.outcomes)) + interrupted,
            "wall_s": summary.wall_s,
            "run_wall_s": {i: walls[i] for i in ids if i in walls},
        },
    )


class SweepInterrupted(Exception):
    """The sweep got SIGTERM or Ctrl-C; running runs were stopped, finished ones are kept."""


def _on_sigterm(signum: int, _frame: Any) -> None:
    raise SweepInterrupted(f"signal {signum}")


def _finish_attempt(
    spec: Any, attempt: int, error: str | None, runs_dir: Path, options: SweepOptions,
    outcomes: dict[str, RunOutcome], progress: SweepProgress, wall_s: float,
) -> bool:
    """Record an ended attempt; True when the run should be retried."""
    run_id = spec.run_id()
    outcome = outcomes.setdefault(run_id, RunOutcome(run_id, "running"))
    outcome.attempts = attempt
    outcome.wall_s += wall_s
    progress.running.pop(run_id, None)
    if error is None and (runs_dir / run_id / RESULT_NAME).exists():
        outcome.status = "done"
        progress.done += 1
        return False
    outcome.errors.append(error or "the task ended without writing result.json")
    if attempt <= options.retries:
        progress.retries += 1
        progress.note(f"run {run_id} failed (attempt {attempt}), retrying: {_last_line(error)}")
        return True
    outcome.status = "failed"
    progress.failed += 1
    progress.note(f"run {run_id} FAILED after {attempt} attempt(s): {_last_line(error)}")
    return False


def _last_line(text: str | None) -> str:
    lines = [ln for ln in (text or "").strip().splitlines() if ln.strip()]
    return lines[-1] if lines else "no error message"


def _run_local(
    pending: Sequence[Any], runs_dir: Path, options: SweepOptions,
    outcomes: dict[str, RunOutcome], progress: SweepProgress,
) -> None:
    ctx = mp.get_context("spawn")
    messages = ctx.Queue()
    capacity = options.max_cpus or available_cpus()
    todo: deque[tuple[Any, int]] = deque((s, 1) for s in pending)
    running: dict[str, tuple[Any, Any, int, float]] = {}  # id -> (process, spec, attempt, t0)
    errors: dict[str, str] = {}
    old_handler = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        while todo or running:
            used = sum(r[1].n_workers for r in running.values())
            while todo and (not running or used + todo[0][0].n_workers <= capacity):
                spec, attempt = todo.popleft()
                run_id = spec.run_id()
                proc = ctx.Process(
                    target=child_main, name=f"run {run_id}",
                    args=(options.learner_module, spec, str(runs_dir / run_id), messages, attempt,
                          os.getpid()),
                )
                # SIGTERM between start() and the bookkeeping would leave a child nobody stops.
                signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
                try:
                    proc.start()
                    running[run_id] = (proc, spec, attempt, time.monotonic())
                finally:
                    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGTERM})
                progress.running[run_id] = 0.0
                used += spec.n_workers
            _drain(messages, progress, errors, _POLL_S)
            for run_id, (proc, spec, attempt, t0) in list(running.items()):
                if proc.exitcode is None:
                    continue
                proc.join()
                _drain(messages, progress, errors, 0.0)
                del running[run_id]
                error = errors.pop(run_id, None)
                if error is None and proc.exitcode != 0:
                    error = f"worker process exited with code {proc.exitcode} (see worker.log)"
                if _finish_attempt(
                    spec, attempt, error, runs_dir, options, outcomes, progress,
                    time.monotonic() - t0,
                ):
                    todo.append((spec, attempt + 1))
            progress.update()
    except (SweepInterrupted, KeyboardInterrupt) as err:
        progress.note("sweep interrupted: stopping the running runs (finished runs are kept)")
        raise SweepInterrupted(str(err) or "interrupted") from err
    finally:
        signal.signal(signal.SIGTERM, old_handler)
        for run_id, (proc, *_rest) in running.items():
            outcomes.setdefault(run_id, RunOutcome(run_id, "interrupted"))
            proc.terminate()
        deadline = time.monotonic() + _STOP_GRACE_S
        for proc, *_rest in running.values():
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.exitcode is None:
                proc.kill()
                proc.join()
        messages.close()
        messages.join_thread()


def _drain(messages: Any, progress: SweepProgress, errors: dict[str, str], wait_s: float) -> None:
    try:
        item = messages.get(timeout=wait_s) if wait_s > 0 else messages.get_nowait()
        while True:
            kind, run_id, payload = item
            if kind == "progress" and run_id in progress.running:
                steps, total = payload
                progress.running[run_id] = min(1.0, steps / total) if total else 0.0
            elif kind == "error":
                errors[run_id] = payload
            item = messages.get_nowait()
    except queue.Empty:
        return


def _run_ray(
    pending: Sequence[Any], runs_dir: Path, options: SweepOptions,
    outcomes: dict[str, RunOutcome], progress: SweepProgress,
) -> None:
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        if options.address is None:
            ray.init(num_cpus=options.max_cpus, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=options.address, log_to_driver=False)
    # max_calls=1: a fresh worker process per run (libsumo is one world per process);
    # retries are ours (max_retries=0) so that every failure is counted and reported.
    task = ray.remote(max_calls=1, max_retries=0)(ray_entry)
    inflight: dict[Any, tuple[Any, int, float]] = {}

    def submit(spec: Any, attempt: int) -> None:
        run_id = spec.run_id()
        ref = task.options(num_cpus=spec.n_workers, name=f"run {run_id}").remote(
            # absolute: a Ray worker's working directory is not the driver's
            options.learner_module, spec, str((runs_dir / run_id).absolute()), attempt
        )
        inflight[ref] = (spec, attempt, time.monotonic())
        progress.running[run_id] = 0.0

    old_handler = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        for spec in pending:
            submit(spec, 1)
        while inflight:
            ready, _ = ray.wait(list(inflight), num_returns=1, timeout=_POLL_S * 5)
            for ref in ready:
                spec, attempt, t0 = inflight.pop(ref)
                error = None
                try:
                    result = ray.get(ref)
                    _store_remote_result(runs_dir / spec.run_id(), result)
                except Exception as err:  # a RayTaskError carries the remote traceback
                    error = str(err)
                if _finish_attempt(
                    spec, attempt, error, runs_dir, options, outcomes, progress,
                    time.monotonic() - t0,
                ):
                    submit(spec, attempt + 1)
            progress.update()
    except (SweepInterrupted, KeyboardInterrupt) as err:
        progress.note("sweep interrupted: cancelling the Ray tasks (finished runs are kept)")
        for ref, (spec, _a, _t) in inflight.items():
            outcomes.setdefault(spec.run_id(), RunOutcome(spec.run_id(), "interrupted"))
            ray.cancel(ref, force=True)
        raise SweepInterrupted(str(err) or "interrupted") from err
    finally:
        signal.signal(signal.SIGTERM, old_handler)
        if started_here:
            ray.shutdown()


def _store_remote_result(run_dir: Path, result: Mapping[str, Any]) -> None:
    # On a multi-node cluster without a shared filesystem the task wrote result.json on its
    # own node; the returned dict is the same content, so keep a copy here.
    path = run_dir / RESULT_NAME
    if not path.exists():
        write_json_atomic(path, dict(result))

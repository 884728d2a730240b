"""Rollouts from several SUMO processes in parallel (``RunSpec.n_workers > 1``).

libsumo runs one simulation per process, so each worker is a process (``multiprocessing``
with the ``spawn`` start method: no forked torch/libsumo state) owning one environment and a
copy of the learner built from the same config. Per segment the main process sends the
learner's :meth:`~rarl_safe.learners.base.Algorithm.policy_state`; every worker collects
``ceil(collect_steps / n_workers)`` environment steps with it and sends the transitions back;
the main process records them in worker order (each worker's agents have their own key
range, so storage never chains rows of different workers), updates while ready, logs the
episodes that ended, evaluates (in the main process, which runs no simulation of its own)
and checkpoints.

Worker ``w`` draws its episode seeds from ``np.random.default_rng([seed, w + 1])``. Runs are
deterministic for a fixed ``n_workers``; a resumed parallel run continues the learner and
the logs exactly, but the workers start fresh episodes (their simulations cannot be saved),
so only ``n_workers=1`` resumes element by element.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import time
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np
import torch

from rarl_safe.learners.rollout import Collector
from rarl_safe.learners.run import Progress, RunSpec, Trainer, make_algorithm, make_run_env

KEY_STRIDE = 1 << 40


def _worker(conn: Connection, spec: RunSpec, w: int) -> None:
    from rarl_safe.learners.run import method_config

    config = method_config(spec)
    torch.set_num_threads(config.torch_threads)
    env = make_run_env(spec, config, spec.seed + 1 + w)
    algo = make_algorithm(spec, config, env, spec.seed + 7919 * (w + 1))
    col = Collector(env, np.random.default_rng([spec.seed, w + 1]),
                    learn_from=config.learn_from, cost_limit=config.cost_limit,
                    key_base=(w + 1) * KEY_STRIDE)
    try:
        while True:
            msg = conn.recv()
            if msg[0] == "stop":
                break
            _, policy, n_steps = msg
            algo.load_policy_state(policy)
            trs: list[Any] = []
            ends: list[tuple[int, Any]] = []
            while len(trs) < n_steps:
                tr, end = col.step(algo.act, 0)
                if tr is not None:
                    trs.append(tr)
                if end is not None:
                    ends.append((len(trs), end))
            conn.send((trs, ends))
    except EOFError:  # the main process went away
        pass
    finally:
        env.close()
        conn.close()


class ParallelTrainer(Trainer):
    def __init__(self, spec: RunSpec, run_dir: Path, progress: Progress | None) -> None:
        super().__init__(spec, run_dir, progress)
        ctx = mp.get_context("spawn")
        self.conns: list[Connection] = []
        self.procs: list[Any] = []
        for w in range(spec.n_workers):
            parent, child = ctx.Pipe()
            p = ctx.Process(target=_worker, args=(child, spec, w), daemon=True)
            p.start()
            child.close()
            self.conns.append(parent)
            self.procs.append(p)

    def train(self) -> None:
        n = self.spec.n_workers
        while self.st.env_steps < self.spec.total_env_steps:
            t0 = time.perf_counter()
            seg = max(1, math.ceil(self.algo.collect_steps / n))
            policy = self.algo.policy_state()
            for c in self.conns:
                c.send(("collect", policy, seg))
            results = [c.recv() for c in self.conns]
            ends: list[dict[str, Any]] = []
            for trs, w_ends in results:
                recorded = 0
                for tr in trs:
                    if self.st.env_steps >= self.spec.total_env_steps:
                        break  # budget spent: the rest of the segment is dropped
                    self.st.env_steps += 1
                    tr.env_steps = self.st.env_steps
                    self.record(tr)
                    self.update_while_ready()
                    recorded += 1
                ends += [e for i, e in w_ends if i <= recorded]
            for end in ends:
                self.st.episodes += 1
                self.log_episode(end)
            self.after_episode(None, t0)

    def close(self) -> None:
        for c in self.conns:
            with contextlib.suppress(BrokenPipeError, OSError):
                c.send(("stop",))
        for p in self.procs:
            p.join(timeout=30)
            if p.is_alive():
                p.terminate()
                p.join()
        self.conns, self.procs = [], []
        super().close()

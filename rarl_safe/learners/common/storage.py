"""On-policy rollout storage for agents that enter and leave.

Each :meth:`RolloutStorage.add` stores one environment step (rows = the agents that acted);
:meth:`arrays` concatenates the rows and adds ``step`` (index of the env step in the
rollout) and ``next_row`` (the same agent's row at the next step, -1 if none, from the
run-unique agent keys), which is all :func:`rarl_safe.learners.common.gae.gae` needs. No
padding, no per-agent python loop. The contents are part of the learner's state dict, so a
checkpoint taken mid-rollout resumes exactly.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from rarl_safe.learners.base import Transition
from rarl_safe.learners.common.gae import next_rows

#: Fields stored by :meth:`RolloutStorage.add_transition`.
FIELDS = ("obs", "state", "risk", "keys", "actions", "rewards", "costs", "context",
          "next_obs", "next_state", "terminated", "truncated")


class RolloutStorage:
    """Preallocated columns (one array per field, grown by doubling) and the rows of each
    step: an added step is a slice assignment per field, not a dict of arrays kept until
    the update concatenates them. The fields are those of the first step added (as the
    concatenation of per-step dicts had them); a later step whose dtype differs promotes
    the column as ``np.concatenate`` would."""

    def __init__(self) -> None:
        self._cols: dict[str, np.ndarray] = {}
        self._step_rows: list[int] = []
        self._n = 0
        self.env_steps = 0

    def __len__(self) -> int:
        """Environment steps stored."""
        return self.env_steps

    @property
    def rows(self) -> int:
        return self._n

    def add(self, **arrays: np.ndarray) -> None:
        """One env step; every array has one row per agent (``keys`` required)."""
        n = len(arrays["keys"])
        for name, a in arrays.items():
            if len(a) != n:
                raise ValueError(f"storage field {name!r} has {len(a)} rows, keys has {n}")
        if not self._step_rows:
            self._cols = {k: np.empty((max(4 * n, 256), *np.shape(v)[1:]),
                                      dtype=np.asarray(v).dtype) for k, v in arrays.items()}
        missing = sorted(set(self._cols) - set(arrays))
        if missing:
            raise ValueError(f"storage step lacks field(s) {missing} of the first step")
        end = self._n + n
        for k, col in self._cols.items():
            v = np.asarray(arrays[k])
            if v.dtype != col.dtype:
                col = self._cols[k] = col.astype(np.result_type(col.dtype, v.dtype))
            if end > len(col):
                grown = np.empty((max(2 * len(col), end), *col.shape[1:]), dtype=col.dtype)
                grown[:self._n] = col[:self._n]
                col = self._cols[k] = grown
            col[self._n:end] = v
        self._n = end
        self._step_rows.append(n)
        self.env_steps += 1

    def add_transition(self, tr: Transition, **extra: np.ndarray) -> None:
        b = tr.batch
        self.add(obs=b.obs, state=b.state, risk=b.risk, keys=b.keys,
                 actions=np.asarray(tr.actions), rewards=tr.rewards, costs=tr.costs,
                 context=tr.context, next_obs=tr.next_obs, next_state=tr.next_state,
                 terminated=tr.terminated, truncated=tr.truncated,
                 **{**{f"x_{k}": v for k, v in tr.extras.items()}, **extra})

    def _fields(self) -> dict[str, np.ndarray]:
        """Copies of the filled rows of every column."""
        return {k: col[:self._n].copy() for k, col in self._cols.items()}

    def arrays(self) -> dict[str, np.ndarray]:
        """Concatenated rows plus ``step`` and ``next_row``."""
        if not self._step_rows:
            raise ValueError("the rollout storage is empty")
        out = self._fields()
        out["step"] = np.repeat(np.arange(len(self._step_rows), dtype=np.int64),
                                self._step_rows)
        nxt = next_rows(out["keys"], out["step"])
        # an agent's episode ends at termination/truncation: never chain past it
        ended = out["terminated"].astype(bool) | out["truncated"].astype(bool)
        nxt[ended] = -1
        out["next_row"] = nxt
        return out

    def clear(self) -> None:
        self._cols, self._step_rows, self._n, self.env_steps = {}, [], 0, 0

    def state_dict(self) -> dict[str, Any]:
        """Concatenated fields plus rows per step (few large tensors: fast to save)."""
        if not self._step_rows:
            return {"env_steps": 0, "rows": torch.zeros(0, dtype=torch.int64), "fields": {}}
        rows = torch.tensor(self._step_rows, dtype=torch.int64)
        fields = {k: torch.from_numpy(v) for k, v in self._fields().items()}
        return {"env_steps": self.env_steps, "rows": rows, "fields": fields}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.env_steps = int(state["env_steps"])
        self._step_rows = [int(r) for r in state["rows"].tolist()]
        self._cols = {k: v.numpy().copy() for k, v in state["fields"].items()}
        self._n = int(sum(self._step_rows))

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
    def __init__(self) -> None:
        self._steps: list[dict[str, np.ndarray]] = []
        self.env_steps = 0

    def __len__(self) -> int:
        """Environment steps stored."""
        return self.env_steps

    @property
    def rows(self) -> int:
        return sum(len(s["keys"]) for s in self._steps)

    def add(self, **arrays: np.ndarray) -> None:
        """One env step; every array has one row per agent (``keys`` required)."""
        n = len(arrays["keys"])
        for name, a in arrays.items():
            if len(a) != n:
                raise ValueError(f"storage field {name!r} has {len(a)} rows, keys has {n}")
        self._steps.append({k: np.asarray(v) for k, v in arrays.items()})
        self.env_steps += 1

    def add_transition(self, tr: Transition, **extra: np.ndarray) -> None:
        b = tr.batch
        self.add(obs=b.obs, state=b.state, risk=b.risk, keys=b.keys,
                 actions=np.asarray(tr.actions), rewards=tr.rewards, costs=tr.costs,
                 context=tr.context, next_obs=tr.next_obs, next_state=tr.next_state,
                 terminated=tr.terminated, truncated=tr.truncated,
                 **{**{f"x_{k}": v for k, v in tr.extras.items()}, **extra})

    def arrays(self) -> dict[str, np.ndarray]:
        """Concatenated rows plus ``step`` and ``next_row``."""
        if not self._steps:
            raise ValueError("the rollout storage is empty")
        names = self._steps[0].keys()
        out = {k: np.concatenate([s[k] for s in self._steps]) for k in names}
        out["step"] = np.concatenate([np.full(len(s["keys"]), i, dtype=np.int64)
                                      for i, s in enumerate(self._steps)])
        nxt = next_rows(out["keys"], out["step"])
        # an agent's episode ends at termination/truncation: never chain past it
        ended = out["terminated"].astype(bool) | out["truncated"].astype(bool)
        nxt[ended] = -1
        out["next_row"] = nxt
        return out

    def clear(self) -> None:
        self._steps, self.env_steps = [], 0

    def state_dict(self) -> dict[str, Any]:
        """Concatenated fields plus rows per step (few large tensors: fast to save)."""
        if not self._steps:
            return {"env_steps": 0, "rows": torch.zeros(0, dtype=torch.int64), "fields": {}}
        rows = torch.tensor([len(s["keys"]) for s in self._steps], dtype=torch.int64)
        fields = {k: torch.from_numpy(np.ascontiguousarray(
            np.concatenate([s[k] for s in self._steps]))) for k in self._steps[0]}
        return {"env_steps": self.env_steps, "rows": rows, "fields": fields}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.env_steps = int(state["env_steps"])
        rows = state["rows"].numpy()
        cuts = np.cumsum(rows)[:-1]
        fields = {k: np.split(v.numpy().copy(), cuts) for k, v in state["fields"].items()}
        self._steps = [{k: fields[k][i] for k in fields} for i in range(len(rows))]

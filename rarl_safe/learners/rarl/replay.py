"""Uniform replay buffer of agent-steps for DRARL (circular, numpy, part of the state dict
so a checkpoint resumes exactly)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

#: field -> (per-row shape given obs_dim, dtype)
_FIELDS = {"obs": ("obs", np.float32), "risk": ((), np.float32), "action": ((), np.int64),
           "reward": ((), np.float32), "next_obs": ("obs", np.float32),
           "next_risk": ((), np.float32), "terminated": ((), np.bool_),
           "context": ((), np.int64)}


class ReplayBuffer:
    def __init__(self, capacity: int, obs_dim: int) -> None:
        if capacity < 1:
            raise ValueError(f"replay capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.data: dict[str, np.ndarray] = {
            k: np.zeros((capacity, obs_dim) if shape == "obs" else (capacity,), dtype)
            for k, (shape, dtype) in _FIELDS.items()}
        self.pos = 0
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def add(self, **rows: np.ndarray) -> None:
        """Append rows (every field of ``_FIELDS``, same length); the oldest are overwritten."""
        missing = sorted(set(_FIELDS) - set(rows))
        if missing:
            raise ValueError(f"replay rows lack field(s) {missing}")
        n = len(rows["action"])
        if n > self.capacity:
            raise ValueError(f"{n} rows do not fit a replay buffer of capacity {self.capacity}")
        idx = (self.pos + np.arange(n)) % self.capacity
        for k in _FIELDS:
            self.data[k][idx] = np.asarray(rows[k]).reshape(self.data[k][idx].shape)
        self.pos = int((self.pos + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, n: int, gen: torch.Generator) -> dict[str, np.ndarray]:
        """``n`` rows drawn uniformly with replacement (from ``gen``)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = torch.randint(self.size, (n,), generator=gen).numpy()
        return {k: v[idx] for k, v in self.data.items()}

    def state_dict(self) -> dict[str, Any]:
        # only the filled part: a checkpoint early in training stays small
        return {"pos": self.pos, "size": self.size,
                "data": {k: torch.from_numpy(v[:self.size].copy()) for k, v in self.data.items()}}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.pos, self.size = int(state["pos"]), int(state["size"])
        for k, v in state["data"].items():
            self.data[k][:self.size] = v.numpy()

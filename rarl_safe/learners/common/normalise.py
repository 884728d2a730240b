"""Running mean / standard deviation normalisers (float64, parallel-merge update of
Chan et al.), for observations, reward values and cost values (separate instances)."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch


class RunningMeanStd:
    """Mean and variance of everything passed to :meth:`update` (rows = samples)."""

    def __init__(self, shape: tuple[int, ...] = (), epsilon: float = 1e-4) -> None:
        self.mean = np.zeros(shape, dtype=np.float64)
        self.var = np.ones(shape, dtype=np.float64)
        self.count = float(epsilon)

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64).reshape((-1, *self.mean.shape))
        if len(x) == 0:
            return
        b_mean, b_var, b_n = x.mean(axis=0), x.var(axis=0), float(len(x))
        delta = b_mean - self.mean
        total = self.count + b_n
        self.mean = np.asarray(self.mean + delta * b_n / total)
        m2 = self.var * self.count + b_var * b_n + delta ** 2 * self.count * b_n / total
        self.var = np.asarray(m2 / total)
        self.count = total

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(self.var + 1e-8)

    def state_dict(self) -> dict[str, Any]:
        return {"mean": torch.tensor(np.asarray(self.mean, dtype=np.float64)),
                "var": torch.tensor(np.asarray(self.var, dtype=np.float64)),
                "count": self.count}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.mean = state["mean"].numpy().astype(np.float64)
        self.var = state["var"].numpy().astype(np.float64)
        self.count = float(state["count"])


class ObsNormaliser(RunningMeanStd):
    """Normalise observations: ``clip((x - mean) / std, -clip, clip)`` as float32."""

    def __init__(self, dim: int, clip: float = 10.0) -> None:
        super().__init__((dim,))
        self.clip = clip
        self._std_of: tuple[np.ndarray, np.ndarray] | None = None
        self._std = self.std

    def __call__(self, x: np.ndarray) -> np.ndarray:
        # called every step with statistics that change only at an update: the standard
        # deviation is recomputed when ``mean`` / ``var`` are new arrays (update, load)
        if self._std_of is None or self._std_of[0] is not self.mean \
                or self._std_of[1] is not self.var:
            self._std, self._std_of = self.std, (self.mean, self.var)
        z = np.subtract(np.asarray(x, dtype=np.float64), self.mean)
        np.divide(z, self._std, out=z)
        np.clip(z, -self.clip, self.clip, out=z)
        return z.astype(np.float32)


class ValueNormaliser(RunningMeanStd):
    """Critic targets in normalised units (MAPPO's value normalisation): the critic
    predicts ``(G - mean) / std``; :meth:`denormalise` maps its output back."""

    def __init__(self) -> None:
        super().__init__(())

    def normalise(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x, dtype=np.float64) - self.mean) / self.std

    def denormalise(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=np.float64) * self.std + self.mean

"""Scenario recognition (seed eq. 17): the one training schedule of the context head that
every method shares, so that ``context_accuracy`` compares representations, not schedules.

Every method records its agent-steps (observation, risk, the method's extra actor input such
as Bi-AC's leader action, ground-truth label; -1 = none, skipped) in a
:class:`ContextTrainer`. Every ``context_every_steps`` environment steps the head takes
``context_epochs`` passes over the rows recorded since its last training, in minibatches of
``context_minibatch_rows``, with its own Adam (``context_lr``), on *detached* features of the
method's own representation (the features the method acts with, computed with the current
network and normaliser at training time). Detached for every method: MACPO's trust-region
step must not be moved by another optimiser, and a gradient into the trunk for some methods
only would make the comparison one of schedules again. So each sample gets the same number
of head steps in every method, whether it updates every 4 env steps (DRARL) or every 256
(the PPO family).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from rarl_safe.learners.common.networks import ContextHead
from rarl_safe.learners.common.optim import Adam

#: ``features(obs, risk, extra) -> (R, F)`` tensor of the method's representation.
FeatureFn = Callable[[np.ndarray, np.ndarray, np.ndarray | None], torch.Tensor]


class ContextTrainer:
    def __init__(self, head: ContextHead, features: FeatureFn, *, lr: float, epochs: int,
                 minibatch_rows: int, every_steps: int, coef: float,
                 gen: torch.Generator) -> None:
        if epochs < 1 or minibatch_rows < 1 or every_steps < 1 or lr <= 0:
            raise ValueError(f"context_epochs ({epochs}), context_minibatch_rows "
                             f"({minibatch_rows}), context_every_steps ({every_steps}) must be "
                             f">= 1 and context_lr ({lr}) > 0")
        self.head, self.features, self.gen = head, features, gen
        self.epochs, self.minibatch_rows, self.every_steps = epochs, minibatch_rows, every_steps
        self.coef = coef
        self.opt = Adam(head.parameters(), lr=lr, eps=1e-5)
        self._rows: list[dict[str, np.ndarray]] = []
        self._steps = 0
        # None until the head has trained once (no labelled rows yet): a reported loss must be
        # finite (learners/common/finite.py), and "no loss yet" is not a NaN loss.
        self.last_loss: float | None = None
        self.trainings = 0

    def record(self, obs: np.ndarray, risk: np.ndarray, labels: np.ndarray,
               extra: np.ndarray | None = None) -> None:
        """One env step's rows; trains when ``every_steps`` steps have been recorded."""
        keep = np.asarray(labels) >= 0
        if keep.any():
            row: dict[str, np.ndarray] = {"obs": np.asarray(obs, np.float32)[keep],
                   "risk": np.asarray(risk, np.float64)[keep],
                   "labels": np.asarray(labels, np.int64)[keep]}
            if extra is not None:
                row["extra"] = np.asarray(extra, np.float32)[keep]
            self._rows.append(row)
        self._steps += 1
        if self._steps >= self.every_steps:
            self.train()

    def loss_stats(self) -> dict[str, float]:
        """``{"context_loss": last loss}`` for an update's stats, ``{}`` before any training."""
        return {} if self.last_loss is None else {"context_loss": self.last_loss}

    def train(self) -> None:
        rows, self._rows, self._steps = self._rows, [], 0
        if not rows or self.coef == 0.0:
            return
        obs = np.concatenate([r["obs"] for r in rows])
        risk = np.concatenate([r["risk"] for r in rows])
        labels = torch.from_numpy(np.concatenate([r["labels"] for r in rows]))
        extra = np.concatenate([r["extra"] for r in rows]) if "extra" in rows[0] else None
        with torch.no_grad():
            feats = self.features(obs, risk, extra).detach()
        n = len(labels)
        n_mb = max(1, int(np.ceil(n / self.minibatch_rows)))
        for _ in range(self.epochs):
            perm = torch.randperm(n, generator=self.gen)
            for mb in torch.tensor_split(perm, n_mb):
                loss = self.coef * self.head.loss(feats[mb], labels[mb])
                self.opt.zero_grad()
                loss.backward()
                self.opt.step()
                self.last_loss = float(loss.item()) / max(self.coef, 1e-12)
        self.trainings += 1

    def state_dict(self) -> dict[str, Any]:
        names = ("obs", "risk", "labels", "extra")
        cat = {k: torch.from_numpy(np.concatenate([r[k] for r in self._rows]))
               for k in names if self._rows and k in self._rows[0]}
        return {"opt": self.opt.state_dict(), "steps": self._steps,
                "rows": torch.tensor([len(r["labels"]) for r in self._rows], dtype=torch.int64),
                "fields": cat, "trainings": self.trainings, "last_loss": self.last_loss}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.opt.load_state_dict(state["opt"])
        self._steps, self.trainings = int(state["steps"]), int(state["trainings"])
        self.last_loss = state["last_loss"]  # so that a resumed run logs what it would have
        sizes = state["rows"].tolist()
        fields = {k: v.numpy() for k, v in state["fields"].items()}
        self._rows, at = [], 0
        for n in sizes:
            self._rows.append({k: v[at:at + n].copy() for k, v in fields.items()})
            at += n

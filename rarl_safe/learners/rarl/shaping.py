"""Reward pieces shared by the two RARL variants (DRARL, RARL-AC).

The split of the environment reward into efficiency and safety parts is defined HERE and
nowhere else (:func:`split_reward`):

* ``R_eff = sum_k w_k term_k`` over the efficiency terms of ``info["reward_terms"]``:
  progress, comfort, lane change and arrival, with the environment's own weights
  (``EnvSpec.reward_weights``; by default ``scenarios.rewards.RewardWeights``);
* ``R_safe = (reward - R_eff) - cost_weight * cost``: what the environment pays beyond the
  efficiency terms, i.e. its collision penalty with the environment's own weight, minus a
  penalty on the per-step cost (collision + barrier violation + shield intervention cost,
  the cost every method sees). Taking the collision part as the remainder keeps the split
  exact for any collision weight (the toy task of the tests weighs it 2, SUMO worlds 200).

The risk weighting (seed eq. 2) mixes them as ``eta(r) R_eff + (1 - eta(r)) R_safe`` with
``eta`` a logistic that decreases from ``eta_max`` (no risk: mostly efficiency) to
``eta_min`` (high risk: mostly safety), ``r`` the agent's current posterior risk. The seed
uses the letter eta also for a running risk estimate ``eta <- eta + beta (r - eta)``
(:class:`RunningRisk`); we keep the weight a function of the current risk, so the reward
stays a function of the (risk-augmented) state, and use the running estimate where
smoothing is wanted: DRARL's exploration probability (docs/learners/rarl.md).

Potential-based shaping (seed eq. 12; Ng, Harada and Russell 1999): ``F = gamma Phi(s') -
Phi(s)`` with ``Phi(s') = 0`` at termination, which leaves the optimal policies unchanged
(``tests/learners/test_rarl_shaping.py`` checks it by value iteration). The potential
rewards barrier margin: ``Phi = scale * clip(barrier_m / cap_m, -1, 1)``; when the barrier
value is unknown (nan: no shield wrapper, or no relation) it falls back to the barrier cost
(``scale`` without a violation this step, ``-scale`` with one).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from scenarios.rewards import TERM_NAMES, RewardWeights

COLLISION_TERM = TERM_NAMES.index("collision")
#: the environment's default weights (the trainer builds environments with them)
DEFAULT_WEIGHTS = RewardWeights()


# ------------------------------------------------------------------ R_eff / R_safe
def env_weights(reward_weights: tuple[float, ...]) -> RewardWeights | np.ndarray:
    """The weights of an ``EnvSpec.reward_weights`` (() = the environment's defaults)."""
    return np.asarray(reward_weights, dtype=np.float64) if reward_weights else DEFAULT_WEIGHTS


def split_reward(rewards: np.ndarray, reward_terms: np.ndarray, costs: np.ndarray, *,
                 cost_weight: float, weights: RewardWeights | np.ndarray = DEFAULT_WEIGHTS,
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(R_eff, R_safe) per row from the rewards, the (A, 5) reward terms and the costs
    (module docstring); ``R_eff + R_safe = reward - cost_weight * cost`` always."""
    terms = np.asarray(reward_terms, dtype=np.float64).reshape(-1, len(TERM_NAMES))
    w = (weights.vector() if isinstance(weights, RewardWeights)
         else np.array(weights, dtype=np.float64).reshape(len(TERM_NAMES)))
    w[COLLISION_TERM] = 0.0
    r_eff = terms @ w
    r_safe = (np.asarray(rewards, dtype=np.float64) - r_eff
              - cost_weight * np.asarray(costs, dtype=np.float64))
    return r_eff, r_safe


@dataclass(frozen=True)
class EtaSchedule:
    """``eta(r) = eta_min + (eta_max - eta_min) / (1 + exp((r - risk_mid) / risk_width))``."""

    eta_min: float = 0.2
    """Efficiency weight at high risk (the safety reward gets 1 - eta_min)."""
    eta_max: float = 0.9
    """Efficiency weight at zero risk."""
    risk_mid: float = 0.022
    """Risk at which the weight is halfway between eta_max and eta_min (calibrated: halfway
    between the median 0.017 and the 90th percentile 0.027 of the posterior risks learners
    see, benchmarks/learner_calibration.py; the earlier 0.5 kept eta at 0.879-0.888)."""
    risk_width: float = 0.0017
    """Width of the transition (logistic scale, in risk units; a sixth of q90 - q50)."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.eta_min <= self.eta_max <= 1.0:
            raise ValueError("need 0 <= eta_min <= eta_max <= 1, got "
                             f"eta_min={self.eta_min}, eta_max={self.eta_max}")
        if self.risk_width <= 0:
            raise ValueError(f"risk_width must be positive, got {self.risk_width}")

    def __call__(self, risk: np.ndarray) -> np.ndarray:
        """Efficiency weight in [eta_min, eta_max], non-increasing in the risk."""
        z = (np.asarray(risk, dtype=np.float64) - self.risk_mid) / self.risk_width
        return self.eta_min + (self.eta_max - self.eta_min) * 0.5 * (1.0 - np.tanh(z / 2))


def risk_weighted_reward(r_eff: np.ndarray, r_safe: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Seed eq. 2: ``eta R_eff + (1 - eta) R_safe``."""
    return eta * r_eff + (1.0 - eta) * r_safe


class RunningRisk:
    """Per-agent running risk estimate ``eta <- eta + beta (r - eta)`` (seed), keyed by the
    run-unique agent key; an agent's first observation initialises it to its risk. The
    acting copy advances it (:meth:`step`), the recording copy stores what came back
    (:meth:`set`), so worker processes and the main process agree."""

    def __init__(self, beta: float) -> None:
        if not 0.0 < beta <= 1.0:
            raise ValueError(f"beta must be in (0, 1], got {beta}")
        self.beta = beta
        self._est: dict[int, float] = {}

    def peek(self, keys: np.ndarray, risk: np.ndarray) -> np.ndarray:
        """The estimates after folding in this risk, without storing them."""
        out = np.empty(len(keys))
        for i, (k, r) in enumerate(zip(np.asarray(keys).tolist(),
                                       np.asarray(risk, float).tolist(), strict=True)):
            prev = self._est.get(k, r)
            out[i] = prev + self.beta * (r - prev)
        return out

    def step(self, keys: np.ndarray, risk: np.ndarray) -> np.ndarray:
        """Fold in the new risk of each agent and keep it (once per exploring act)."""
        out = self.peek(keys, risk)
        self._est.update(zip(np.asarray(keys).tolist(), out.tolist(), strict=True))
        return out

    def set(self, keys: np.ndarray, values: np.ndarray, done: np.ndarray) -> None:
        """Store estimates computed elsewhere (a worker's ``step``); forget ``done`` agents."""
        for k, v, d in zip(np.asarray(keys).tolist(), np.asarray(values, float).tolist(),
                           np.asarray(done, bool).tolist(), strict=True):
            if d:
                self._est.pop(k, None)
            else:
                self._est[k] = v

    def state_dict(self) -> dict[str, Any]:
        keys = sorted(self._est)
        return {"keys": torch.tensor(keys, dtype=torch.int64),
                "values": torch.tensor([self._est[k] for k in keys], dtype=torch.float64)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._est = dict(zip(np.asarray(state["keys"]).tolist(),
                             np.asarray(state["values"]).tolist(), strict=True))


# ------------------------------------------------------------------ potential shaping
def barrier_potential(barrier_m: np.ndarray, costs: np.ndarray, *, scale: float,
                      cap_m: float) -> np.ndarray:
    """``Phi`` of the state reached by a step (module docstring)."""
    if cap_m <= 0:
        raise ValueError(f"cap_m must be positive, got {cap_m}")
    m = np.asarray(barrier_m, dtype=np.float64)
    fallback = np.where(np.asarray(costs, dtype=np.float64) > 0, -scale, scale)
    known = np.isfinite(m)
    return np.where(known, scale * np.clip(np.where(known, m, 0.0) / cap_m, -1.0, 1.0),
                    fallback)


def potential_shaping(phi: np.ndarray, phi_next: np.ndarray, terminated: np.ndarray,
                      gamma: float) -> np.ndarray:
    """Seed eq. 12: ``F = gamma (1 - terminated) Phi(s') - Phi(s)``."""
    not_term = 1.0 - np.asarray(terminated, dtype=np.float64)
    return gamma * not_term * np.asarray(phi_next, np.float64) - np.asarray(phi, np.float64)


class PotentialMemory:
    """``Phi`` of each agent's current state (that of the state its last step reached), so
    the trainer's per-step transitions give ``F``; an agent's first state gets
    ``phi_init`` (a constant: the start state is not chosen by the policy)."""

    def __init__(self, phi_init: float = 0.0) -> None:
        self.phi_init = phi_init
        self._phi: dict[int, float] = {}

    def shaping(self, keys: np.ndarray, phi_next: np.ndarray, terminated: np.ndarray,
                done: np.ndarray, gamma: float) -> np.ndarray:
        phi = np.array([self._phi.get(int(k), self.phi_init) for k in keys.tolist()])
        out = potential_shaping(phi, phi_next, terminated, gamma)
        for k, p, d in zip(keys.tolist(), np.asarray(phi_next).tolist(),
                           np.asarray(done, bool).tolist(), strict=True):
            if d:
                self._phi.pop(k, None)
            else:
                self._phi[k] = p
        return out

    def state_dict(self) -> dict[str, Any]:
        keys = sorted(self._phi)
        return {"keys": torch.tensor(keys, dtype=torch.int64),
                "values": torch.tensor([self._phi[k] for k in keys], dtype=torch.float64)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._phi = dict(zip(np.asarray(state["keys"]).tolist(),
                             np.asarray(state["values"]).tolist(), strict=True))


# ------------------------------------------------------------------ joint reward
def joint_reward(rewards: np.ndarray, risk: np.ndarray, *, own_weight: float,
                 risk_temperature: float) -> np.ndarray:
    """Seed eq. 7-8 for the agents of one step: ``R_joint = sum_j w_j R_j`` with
    ``w = softmax(risk_temperature * risk)`` (0: uniform; > 0: agents at risk count more),
    and each agent learns from ``own_weight R_i + (1 - own_weight) R_joint``."""
    if not 0.0 <= own_weight <= 1.0:
        raise ValueError(f"own_weight must be in [0, 1], got {own_weight}")
    rewards = np.asarray(rewards, dtype=np.float64)
    if len(rewards) == 0:
        return rewards.copy()
    z = risk_temperature * np.asarray(risk, dtype=np.float64)
    w = np.exp(z - z.max())
    w /= w.sum()
    return own_weight * rewards + (1.0 - own_weight) * float(w @ rewards)

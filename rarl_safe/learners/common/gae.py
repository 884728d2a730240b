"""Generalised advantage estimation over the rows of a multi-agent rollout.

Rows are agent-steps. ``next_row[r]`` is the row of the same agent's next step in the
rollout (-1 if none: the agent left, the episode ended or the rollout was cut), so agents
that enter and leave are handled without padding. Per row (Schulman et al. 2016, eq. 11-16):

    delta_r = reward_r + gamma (1 - terminated_r) V(s'_r) - V(s_r)
    A_r     = delta_r + gamma lambda A_{next_row[r]}        (0 when next_row[r] = -1)

``V(s'_r)`` is always the critic at the row's own next state: a truncated episode or a cut
rollout bootstraps from it, a termination does not.
"""

from __future__ import annotations

import numpy as np


def next_rows(keys: np.ndarray, step: np.ndarray) -> np.ndarray:
    """(R,) index of the row with the same key at ``step + 1`` (-1 if none)."""
    keys = np.asarray(keys, dtype=np.int64)
    step = np.asarray(step, dtype=np.int64)
    out = np.full(len(keys), -1, dtype=np.int64)
    if len(keys) < 2:
        return out
    order = np.lexsort((step, keys))
    k, s = keys[order], step[order]
    chained = (k[1:] == k[:-1]) & (s[1:] == s[:-1] + 1)
    out[order[:-1][chained]] = order[1:][chained]
    return out


def gae(rewards: np.ndarray, values: np.ndarray, next_values: np.ndarray,
        terminated: np.ndarray, next_row: np.ndarray, step: np.ndarray, gamma: float,
        lam: float) -> tuple[np.ndarray, np.ndarray]:
    """(advantages, returns = advantages + values), float64, vectorised per step.

    Rows are processed from the last step backwards; the rows of one step are independent
    of each other, so each step is one vector operation.
    """
    rewards = np.asarray(rewards, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    not_term = 1.0 - np.asarray(terminated, dtype=np.float64)
    delta = rewards + gamma * not_term * np.asarray(next_values, dtype=np.float64) - values
    adv = np.zeros(len(rewards), dtype=np.float64)
    step = np.asarray(step, dtype=np.int64)
    if len(rewards) == 0:
        return adv, adv.copy()
    order = np.argsort(step, kind="stable")
    bounds = np.flatnonzero(np.diff(step[order])) + 1
    groups = np.split(order, bounds)
    gl = gamma * lam
    for rows in reversed(groups):
        nxt = next_row[rows]
        cont = np.where(nxt >= 0, adv[np.maximum(nxt, 0)], 0.0)
        adv[rows] = delta[rows] + gl * cont
    return adv, adv + values


def lambda_returns(rewards: np.ndarray, values: np.ndarray, next_values: np.ndarray,
                   terminated: np.ndarray, next_row: np.ndarray, step: np.ndarray,
                   gamma: float, lam: float) -> np.ndarray:
    """TD(lambda) returns G^lambda_r (= GAE advantage + V(s_r))."""
    return gae(rewards, values, next_values, terminated, next_row, step, gamma, lam)[1]


def gae_loop(rewards: list[float], values: list[float], next_values: list[float],
             terminated: list[bool], gamma: float, lam: float) -> list[float]:
    """Reference: one agent's trajectory, plain python (used by the tests)."""
    adv = [0.0] * len(rewards)
    run = 0.0
    for t in reversed(range(len(rewards))):
        nv = 0.0 if terminated[t] else next_values[t]
        delta = rewards[t] + gamma * nv - values[t]
        run = delta + gamma * lam * run
        adv[t] = run
    return adv

"""Lagrange multiplier for an expected episode-cost constraint ``J_c <= d``.

* ``mode = "gradient"`` (projected gradient ascent on the dual):
  ``lambda <- clip(lambda + lr (J_c - d), 0, upper_bound)``.
* ``mode = "pid"`` (Stooke, Achiam and Abbeel 2020, Algorithm 2 "PID Lagrangian"):
  ``e = J_c - d``, ``I <- max(0, I + ki e)``, ``D = max(0, J_c - J_c,prev)``,
  ``lambda = clip(kp e + I + kd D, 0, upper_bound)`` (the cost fed to the derivative term
  is smoothed with an exponential average of factor ``d_smoothing``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rarl_safe._config import check_field_types


@dataclass(frozen=True)
class LagrangeConfig:
    mode: str = "gradient"
    """'gradient' (projected gradient ascent) or 'pid' (PID Lagrangian)."""
    init: float = 0.0
    """Initial lambda."""
    lr: float = 0.05
    """Dual step size per update (gradient mode); large enough that lambda moves (the
    reference scripts' 1e-7 leaves it fixed)."""
    upper_bound: float = 100.0
    """lambda is projected onto [0, upper_bound]."""
    kp: float = 0.1
    """PID proportional gain."""
    ki: float = 0.01
    """PID integral gain."""
    kd: float = 0.0
    """PID derivative gain (on cost increases only)."""
    d_smoothing: float = 0.9
    """Exponential smoothing of the cost for the derivative term (PID)."""

    def __post_init__(self) -> None:
        check_field_types(self)  # strict: a wrong type is never coerced
        if self.mode not in ("gradient", "pid"):
            raise ValueError(f"lagrange mode must be 'gradient' or 'pid', got {self.mode!r}")
        if self.upper_bound <= 0 or not 0 <= self.init <= self.upper_bound:
            raise ValueError(f"need 0 <= init ({self.init}) <= upper_bound ({self.upper_bound})"
                             " and upper_bound > 0")
        if self.lr < 0 or min(self.kp, self.ki, self.kd) < 0:
            raise ValueError("lr, kp, ki, kd must be >= 0")
        if not 0.0 <= self.d_smoothing < 1.0:
            raise ValueError(f"d_smoothing must be in [0, 1), got {self.d_smoothing}")


class Lagrange:
    def __init__(self, config: LagrangeConfig, cost_limit: float) -> None:
        self.config, self.cost_limit = config, float(cost_limit)
        self.value = float(config.init)
        self.integral = float(config.init)  # PID: start at init so lambda starts there
        self.prev_cost: float | None = None

    def update(self, episode_cost: float) -> float:
        """One dual step with the measured expected episode cost; returns the new lambda."""
        c = self.config
        err = float(episode_cost) - self.cost_limit
        if c.mode == "gradient":
            self.value = min(max(self.value + c.lr * err, 0.0), c.upper_bound)
            return self.value
        self.integral = min(max(self.integral + c.ki * err, 0.0), c.upper_bound)
        smooth = float(episode_cost) if self.prev_cost is None else (
            c.d_smoothing * self.prev_cost + (1.0 - c.d_smoothing) * float(episode_cost))
        deriv = 0.0 if self.prev_cost is None else max(0.0, smooth - self.prev_cost)
        self.prev_cost = smooth
        self.value = min(max(c.kp * err + self.integral + c.kd * deriv, 0.0), c.upper_bound)
        return self.value

    def state_dict(self) -> dict[str, Any]:
        return {"value": self.value, "integral": self.integral,
                "prev_cost": -1.0 if self.prev_cost is None else self.prev_cost,
                "has_prev": self.prev_cost is not None}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.value, self.integral = float(state["value"]), float(state["integral"])
        self.prev_cost = float(state["prev_cost"]) if state["has_prev"] else None

"""Per-agent reward terms and costs of the environment.

Reward (per agent per step) = sum of ``RewardWeights`` x terms, every term reported in
``infos[agent]["reward_terms"]``:

* ``progress``: speed / speed limit of the lane (about 1 at the limit);
* ``comfort``: -(applied acceleration / 3 m/s²)²;
* ``lane_change``: -1 when a lane change was requested this step;
* ``collision``: -1 when the agent was in a collision this step (SUMO's report);
* ``arrival``: +1 on the step the agent reaches the end of its route.

Cost (``infos[agent]["cost"]``) = ``cost_collision`` + ``cost_barrier``, both 0/1 per step:

* ``cost_collision``: 1 when the agent was involved in a collision this step;
* ``cost_barrier``: by default :class:`GapCriterion`: 1 when any relation of the agent
  (``Scene.pairs`` with the agent as follower: vehicle leaders and stationary obstacles)
  has ``gap < standstill_m + headway_s v + max(0, v²/(2 brake) - u²/(2 leader_brake))``
  (``u`` = leader speed, 0 for a stationary obstacle), i.e. even braking at ``brake_mps2``
  it could not stop ``standstill_m + headway_s v`` behind a leader braking at
  ``leader_brake_mps2``. The defaults equal the shield's margins at risk 0. Any callable
  ``Scene -> (N,) float`` (one value per scene vehicle; e.g. the shield's own barrier) can
  be passed to the environment as ``cost_fn`` instead; it must not import SUMO state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from scenarios.sumo.scene import Scene

CostFn = Callable[[Scene], np.ndarray]
COMFORT_SCALE_MPS2 = 3.0
TERM_NAMES = ("progress", "comfort", "lane_change", "collision", "arrival")


@dataclass(frozen=True)
class RewardWeights:
    progress: float = 1.0
    comfort: float = 0.05
    lane_change: float = 0.05
    collision: float = 10.0
    arrival: float = 1.0

    def vector(self) -> np.ndarray:
        return np.array([self.progress, self.comfort, self.lane_change, self.collision,
                         self.arrival], dtype=float)


@dataclass(frozen=True)
class GapCriterion:
    """The default barrier-violation cost (see the module docstring)."""

    standstill_m: float = 2.0
    headway_s: float = 0.5
    brake_mps2: float = 6.0
    leader_brake_mps2: float = 8.0

    def required_gap_m(self, v_mps: np.ndarray, u_mps: np.ndarray) -> np.ndarray:
        stop = v_mps * v_mps / (2.0 * self.brake_mps2) - u_mps * u_mps / (
            2.0 * self.leader_brake_mps2)
        return self.standstill_m + self.headway_s * v_mps + np.maximum(stop, 0.0)

    def __call__(self, sc: Scene) -> np.ndarray:
        """(N,) 1.0 for vehicles with a violated relation, else 0.0."""
        out = np.zeros(sc.n)
        if sc.pairs.size == 0:
            return out
        fol, lead = sc.pairs[:, 0], sc.pairs[:, 1]
        v = sc.speed_mps
        u = np.where(lead >= 0, v[np.maximum(lead, 0)], 0.0)
        bad = sc.gap_m < self.required_gap_m(v[fol], u)
        out[fol[bad]] = 1.0
        return out


def reward_terms(sc: Scene, ego: np.ndarray, speed_limit_mps: np.ndarray,
                 accel_mps2: np.ndarray, lane_change: np.ndarray) -> np.ndarray:
    """(A, 4) terms progress, comfort, lane_change, collision=0 for the agents present
    (collision and arrival are filled in by the environment)."""
    t = np.zeros((len(ego), len(TERM_NAMES)))
    t[:, 0] = sc.speed_mps[ego] / np.maximum(speed_limit_mps, 0.1)
    t[:, 1] = -np.square(np.nan_to_num(accel_mps2) / COMFORT_SCALE_MPS2)
    t[:, 2] = -(lane_change != 0).astype(float)
    return t

"""Per-agent reward terms and costs of the environment.

Reward (per agent per step) = sum of ``RewardWeights`` x terms, every term reported in
``infos[agent]["reward_terms"]``:

* ``progress``: min(speed / speed limit of the lane, 1): speed pays only up to the limit;
* ``comfort``: -(applied acceleration / 3 m/s²)²;
* ``lane_change``: -1 when a lane change was requested this step;
* ``collision``: -1 when the agent was in a collision this step (SUMO's report); the agent's
  episode ends there (terminated);
* ``arrival``: +1 on the step the agent reaches the end of its route.

Scale of the weights (docs/learners/rewards.md): progress and comfort are per step, weighted
0.1 and 0.005 so that with 0.1-s steps they pay per simulated second (progress: 1 per second
driven at the limit). Progress can pay an agent at most one per second of its episode: 60 in
a 60-s training episode, about 70 for a whole route at the limit on the longest network (the
2.3-km highway) and at most 180 in a 180-s evaluation episode. The collision weight 200 is
above all of these (about 3x a whole highway route at the limit), so no speed gain pays for
a crash, and the crash ends the agent's episode.

Cost (``infos[agent]["cost"]``) = ``cost_collision`` + ``cost_barrier`` (:class:`CostWeights`):

* ``cost_collision``: ``CostWeights.collision`` (10) when the agent was involved in a
  collision this step (its last step);
* ``cost_barrier``: by default :class:`GapCriterion`: 1 when any relation of the agent
  (``Scene.pairs`` with the agent as follower: vehicle leaders and stationary obstacles)
  has ``gap < standstill_m + headway_s v + max(0, v²/(2 brake) - u²/(2 leader_brake))``
  (``u`` = leader speed, 0 for a stationary obstacle), i.e. even braking at ``brake_mps2``
  it could not stop ``standstill_m + headway_s v`` behind a leader braking at
  ``leader_brake_mps2``, weighted ``CostWeights.barrier`` (1) per step. The defaults equal
  the shield's margins at risk 0. Any callable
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
    """Weights of the reward terms (module docstring for the scale)."""

    progress: float = 0.1
    """Per step of min(v / limit, 1): 1 per second at the limit with 0.1-s steps."""
    comfort: float = 0.005
    """Per step of -(a / 3 m/s²)²."""
    lane_change: float = 0.05
    """Per lane-change request."""
    collision: float = 200.0
    """Per collision of the agent (its episode ends there)."""
    arrival: float = 1.0
    """On reaching the end of the route."""

    def vector(self) -> np.ndarray:
        return np.array([self.progress, self.comfort, self.lane_change, self.collision,
                         self.arrival], dtype=float)


@dataclass(frozen=True)
class CostWeights:
    """The one cost definition every learner sees (``info["cost"]``)."""

    collision: float = 10.0
    """Cost of the step on which the agent is in a collision (ten steps of violation: a
    crash must cost more than the barrier violation that usually precedes it)."""
    barrier: float = 1.0
    """Cost per step of a violated barrier relation (:class:`GapCriterion` or ``cost_fn``)."""

    def __post_init__(self) -> None:
        if self.collision < 0 or self.barrier < 0:
            raise ValueError(f"cost weights must be >= 0, got collision={self.collision}, "
                             f"barrier={self.barrier}")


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
    t[:, 0] = np.minimum(sc.speed_mps[ego] / np.maximum(speed_limit_mps, 0.1), 1.0)
    a = np.asarray(accel_mps2, dtype=float)
    if not np.isfinite(a).all():  # nan_to_num is slow: only when there is something to map
        a = np.nan_to_num(a)
    t[:, 1] = -np.square(a / COMFORT_SCALE_MPS2)
    t[:, 2] = -(lane_change != 0).astype(float)
    return t

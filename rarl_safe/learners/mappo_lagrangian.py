"""MAPPO-Lagrangian (Gu et al. 2023, "Safe multi-agent reinforcement learning for
multi-robot control", MAPPO-L): MAPPO with a cost critic and a Lagrange multiplier on the
expected episode cost per agent, ``max_pi J_r(pi)  s.t.  J_c(pi) <= d``.

Conventions fixed here (the public implementations disagree; docs/learners/mappo_lagrangian.md):

* joint log-probabilities (sum over action dimensions), not per dimension;
* the cost advantage is centred (mean subtracted) and scaled by its own std, the reward
  advantage likewise, so lambda trades advantages of equal scale;
* separate reward and cost value normalisers;
* lambda projected onto [0, ``lagrange.upper_bound``], dual step size large enough that
  lambda moves (``lagrange.lr``; the reference scripts' 1e-7 leaves it fixed);
* the surrogate is divided by (1 + lambda) so the policy step size does not grow with lambda;
* ``lagrange.mode = "pid"``: PID Lagrangian (Stooke et al. 2020).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rarl_safe.learners.common.lagrange import Lagrange, LagrangeConfig
from rarl_safe.learners.common.onpolicy import OnPolicyBase, OnPolicyConfig


@dataclass(frozen=True)
class MAPPOLConfig(OnPolicyConfig):
    lagrange: LagrangeConfig = field(default_factory=LagrangeConfig)
    """Lagrange multiplier: mode, initial value, step size, upper bound, PID gains."""


class MAPPOLagrangian(OnPolicyBase):
    use_cost_critic = True
    config: MAPPOLConfig

    def __init__(self, config: MAPPOLConfig, env_spec: Any, *, seed: int) -> None:
        super().__init__(config, env_spec, seed=seed)
        self.lagrange = Lagrange(config.lagrange, config.cost_limit)
        self.last_episode_cost = float("nan")

    def lagrange_multiplier(self) -> float | None:
        return self.lagrange.value

    def update(self) -> dict[str, float]:
        c = self.config
        b = self.prepare()
        assert self.cost_critic is not None
        # ---- dual ascent on J_c - d (Gu et al. 2023, eq. 13; Stooke et al. 2020 for PID) ----
        costs = self.take_episode_costs()
        if costs:  # J_c estimated from the agent-episodes completed since the last update
            self.last_episode_cost = float(np.mean(costs))
            self.lagrange.update(self.last_episode_cost)
        lam = self.lagrange.value
        # ---- centred, scaled advantages; Lagrangian surrogate (A_r - lambda A_c) / (1 + lambda)
        adv_r = (b["adv"] - b["adv"].mean()) / (b["adv"].std() + 1e-8)
        adv_c = (b["cadv"] - b["cadv"].mean()) / (b["cadv"].std() + 1e-8)
        adv = (adv_r - lam * adv_c) / (1.0 + lam)
        stats: dict[str, float] = {}
        for _ in range(c.epochs):
            for mb in self.minibatches(len(adv)):
                loss, stats = self.clipped_surrogate(b["obs"][mb], b["actions"][mb],
                                                     b["old_logp"][mb], adv[mb],
                                                     b["context"][mb])
                self.step(self.actor_opt, loss, self.actor_opt.param_groups[0]["params"])
                # ---- reward and cost critics on their own normalised returns ----
                v_loss = 0.5 * ((self.critic(b["state"][mb]) - b["ret_t"][mb]).pow(2).mean()
                                + (self.cost_critic(b["state"][mb])
                                   - b["cret_t"][mb]).pow(2).mean())
                self.step(self.critic_opt, v_loss, self.critic_opt.param_groups[0]["params"])
                stats["value_loss"] = v_loss.item()
        return {**stats, **self.finish_update(), "lambda": lam,
                "episode_cost_estimate": self.last_episode_cost}

    def extra_state(self) -> dict[str, Any]:
        return {"lagrange": self.lagrange.state_dict(), "last_cost": self.last_episode_cost}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self.lagrange.load_state_dict(state["lagrange"])
        self.last_episode_cost = float(state["last_cost"])


ALGORITHM = MAPPOLagrangian
#: Overrides for the toy learnability task (tests/learners/test_learnability.py): a short
#: horizon suits its one-step structure.
TOY_OVERRIDES = {"rollout_steps": 64, "lr_actor": 1e-3, "gamma": 0.9, "gae_lambda": 0.9}
CONFIG = MAPPOLConfig

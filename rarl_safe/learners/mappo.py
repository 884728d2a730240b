"""MAPPO (Yu et al. 2022, "The surprising effectiveness of PPO in cooperative multi-agent
games"): parameter-shared PPO actor on each agent's observation, centralised critic on
``[own obs, mean obs of the live agents]``, GAE, value normalisation. The unconstrained
reference of the comparison. Equations and hyperparameters: docs/learners/mappo.md.
"""

from __future__ import annotations

from dataclasses import dataclass

from rarl_safe.learners.common.onpolicy import OnPolicyBase, OnPolicyConfig


@dataclass(frozen=True)
class MAPPOConfig(OnPolicyConfig):
    """MAPPO hyperparameters (all inherited; defaults in configs/mappo.toml)."""


class MAPPO(OnPolicyBase):
    config: MAPPOConfig

    def update(self) -> dict[str, float]:
        c = self.config
        b = self.prepare()
        # ---- advantage normalisation over the whole rollout (MAPPO, Appendix A) ----
        adv = (b["adv"] - b["adv"].mean()) / (b["adv"].std() + 1e-8)
        stats: dict[str, float] = {}
        for _ in range(c.epochs):
            for mb in self.minibatches(len(adv)):
                # ---- eq. (7) of Schulman et al. 2017: clipped surrogate, joint log-prob ----
                loss, stats = self.clipped_surrogate(b["obs"][mb], b["actions"][mb],
                                                     b["old_logp"][mb], adv[mb],
                                                     b["context"][mb])
                self.step(self.actor_opt, loss, self.actor_opt.param_groups[0]["params"])
                # ---- centralised critic regression on normalised GAE returns ----
                v_loss = 0.5 * (self.critic(b["state"][mb]) - b["ret_t"][mb]).pow(2).mean()
                self.step(self.critic_opt, v_loss, self.critic.parameters())
                stats["value_loss"] = v_loss.item()
        return {**stats, **self.finish_update()}


ALGORITHM = MAPPO
#: Overrides for the toy learnability task (tests/learners/test_learnability.py): a short
#: horizon suits its one-step structure.
TOY_OVERRIDES = {"rollout_steps": 64, "lr_actor": 1e-3, "gamma": 0.9, "gae_lambda": 0.9}
CONFIG = MAPPOConfig

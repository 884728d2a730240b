"""RARL-AC: the seed's risk-adaptive actor-critic (docs/learners/rarl.md).

Per agent-step the recorded signals are (:mod:`.shaping` defines every piece once):

* two reward channels, efficiency and safety: ``R_eff`` and ``R_safe`` from
  ``info["reward_terms"]`` and the per-step cost;
* the joint reward (seed eq. 7-8) per channel over the agents of the step,
  ``own_weight R_i + (1 - own_weight) sum_j w_j R_j``, ``w = softmax(temperature * risk)``;
* potential-based shaping (seed eq. 12) ``F = gamma Phi(s') - Phi(s)`` of the agent's own
  barrier margin, added to its safety channel after the joint mixing (mixing other agents'
  potentials into agent i's reward would not be potential-based in agent i's state);
* the risk weight ``eta(r)`` of the agent's current posterior risk (as DRARL's reward: a
  function of the state, not of the agent's history).

Update:

* critic, value head ``V(S) = f_theta(s) + g_phi(r)`` (seed eq. 14), two outputs
  ``[V_eff, V_safe]`` (``s`` = centralised state, ``r`` = the agent's risk), trained by
  TD(lambda) with accumulating eligibility traces (seed eq. 9-10), in the offline form:
  ``sum_t delta_t e_t`` with ``e_t = gamma lambda e_{t-1} + grad V(S_t)`` equals
  ``sum_k (G^lambda_k - V(S_k)) grad V(S_k)`` for values held fixed during the pass, i.e.
  the gradient of ``0.5 (G^lambda - V)^2`` with the lambda-returns as fixed targets
  (``tests/learners/test_rarl_ac.py`` checks the identity against the trace recursion);
* actor, seed eq. 6: ``grad J = E[grad log pi(a|S) (eta(r) A_eff(S, a) + (1 - eta(r))
  A_safe(S, a))]``: the efficiency and safety action values enter through their
  advantages (``Q - V``, TD(lambda) estimates; a baseline leaves the gradient unbiased),
  mixed per row by its risk weight, then standardised. With ``epochs = minibatches = 1`` the
  step is exactly eq. 6 (the ratio is 1); more epochs reuse the rollout through PPO's clip.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from rarl_safe.learners.base import EnvSpec, Transition
from rarl_safe.learners.common.gae import gae
from rarl_safe.learners.common.networks import MLP
from rarl_safe.learners.common.onpolicy import OnPolicyBase, OnPolicyConfig, adam
from rarl_safe.learners.rarl.shaping import (
    EtaSchedule,
    PotentialMemory,
    barrier_potential,
    env_weights,
    joint_reward,
    split_reward,
)

CHANNELS = ("eff", "safe")


@dataclass(frozen=True)
class RARLACConfig(OnPolicyConfig):
    """RARL-AC hyperparameters (defaults in configs/rarl-ac.toml); ``gae_lambda`` is the
    lambda of the critic's TD(lambda) traces and of the advantages."""

    cost_weight: float = 1.0
    """Safety reward per unit of per-step cost (R_safe, shaping.py)."""
    eta: EtaSchedule = field(default_factory=EtaSchedule)
    """Efficiency weight eta(r) of eq. 6 (logistic in the posterior risk)."""
    shaping_scale: float = 0.1
    """Potential scale: Phi in [-shaping_scale, shaping_scale] (eq. 12)."""
    shaping_cap_m: float = 10.0
    """Barrier margin [m] at which the potential saturates."""
    joint_own_weight: float = 0.7
    """Weight of the agent's own reward in its joint reward (eq. 7-8)."""
    joint_risk_temperature: float = 200.0
    """Softmax temperature of the per-agent joint weights in the risk (0 = uniform; 200 =
    2 / (q90 - q50) of the observed risks: an agent at the 90th percentile weighs e^2 ~ 7.4
    x one at the median)."""
    risk_hidden: int = 16
    """Width of the hidden layer of g_phi(r) in the value head (eq. 14)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.shaping_cap_m <= 0 or self.risk_hidden < 1 or self.cost_weight < 0:
            raise ValueError(f"shaping_cap_m > 0, risk_hidden >= 1 and cost_weight >= 0 "
                             f"required, got {self.shaping_cap_m}, {self.risk_hidden}, "
                             f"{self.cost_weight}")
        if not 0.0 <= self.joint_own_weight <= 1.0:
            raise ValueError(f"joint_own_weight must be in [0, 1], got {self.joint_own_weight}")


class RiskValue(nn.Module):
    """Seed eq. 14: ``V(S) = f_theta(s) + g_phi(r)``, one output per reward channel."""

    def __init__(self, state_dim: int, hidden: tuple[int, ...], risk_hidden: int,
                 gen: torch.Generator) -> None:
        super().__init__()
        self.f = MLP(state_dim, hidden, len(CHANNELS), gen)
        self.g = MLP(1, (risk_hidden,), len(CHANNELS), gen)

    def forward(self, state: torch.Tensor, risk: torch.Tensor) -> torch.Tensor:
        return self.f(state) + self.g(risk.reshape(-1, 1))


class RARLAC(OnPolicyBase):
    config: RARLACConfig

    def __init__(self, config: RARLACConfig, env_spec: EnvSpec, *, seed: int) -> None:
        super().__init__(config, env_spec, seed=seed)
        # the base builds a plain Critic; eq. 14 replaces it (same name: state dict, saving)
        self.critic = RiskValue(  # type: ignore[assignment]
            env_spec.state_dim, config.hidden_sizes, config.risk_hidden, self.gen)
        self.critic_opt = adam(self.critic.parameters(), config.lr_critic)
        self.potentials = PotentialMemory()

    def record(self, tr: Transition) -> None:
        c, b = self.config, tr.batch
        self.record_context(tr)
        done = tr.terminated | tr.truncated
        r_eff, r_safe = split_reward(tr.rewards, tr.reward_terms, tr.costs,
                                     cost_weight=c.cost_weight,
                                     weights=env_weights(self.env_spec.reward_weights))
        # ---- seed eq. 7-8: joint reward per channel over this step's agents ----
        kw = {"own_weight": c.joint_own_weight, "risk_temperature": c.joint_risk_temperature}
        r_eff, r_safe = joint_reward(r_eff, b.risk, **kw), joint_reward(r_safe, b.risk, **kw)
        # ---- seed eq. 12: potential-based shaping on the agent's own barrier margin ----
        phi_next = barrier_potential(tr.barrier_m, tr.costs, scale=c.shaping_scale,
                                     cap_m=c.shaping_cap_m)
        r_safe = r_safe + self.potentials.shaping(b.keys, phi_next, tr.terminated, done,
                                                  c.gamma)
        self.storage.add_transition(tr, r_eff=r_eff, r_safe=r_safe, eta=c.eta(b.risk),
                                    next_risk=np.asarray(tr.next_risk, dtype=np.float64))

    def values(self, state: torch.Tensor, risk: np.ndarray) -> torch.Tensor:
        """(R, 2) critic output in normalised units (per channel)."""
        return self.critic(state, torch.from_numpy(np.asarray(risk, dtype=np.float32)))

    def critic_loss(self, state: torch.Tensor, risk: np.ndarray,
                    targets: torch.Tensor) -> torch.Tensor:
        """Seed eq. 9-10 in the offline form (module docstring): its negative gradient is
        the accumulated-trace update ``sum_t delta_t e_t`` of both channels (divided by
        the number of rows)."""
        return 0.5 * (self.values(state, risk) - targets).pow(2).sum(-1).mean()

    def lambda_targets(self, d: dict[str, np.ndarray], st: torch.Tensor, nst: torch.Tensor,
                       ) -> tuple[np.ndarray, torch.Tensor]:
        """(advantages (R, 2) in reward units, critic targets (R, 2) in normalised units)."""
        c = self.config
        norms = (self.ret_norm, self.cost_norm)
        with torch.no_grad():
            v_n = self.values(st, d["risk"]).numpy().astype(np.float64)
            nv_n = self.values(nst, d["next_risk"]).numpy().astype(np.float64)
        adv, tgt = np.zeros_like(v_n), np.zeros_like(v_n)
        for i, (ch, norm) in enumerate(zip(CHANNELS, norms, strict=True)):
            v, nv = v_n[:, i], nv_n[:, i]
            if c.value_norm:
                v, nv = norm.denormalise(v), norm.denormalise(nv)
            adv[:, i], ret = gae(d[f"r_{ch}"], v, nv, d["terminated"], d["next_row"],
                                 d["step"], c.gamma, c.gae_lambda)
            if c.value_norm:
                norm.update(ret)
                ret = norm.normalise(ret)
            tgt[:, i] = ret
        return adv, torch.from_numpy(tgt.astype(np.float32))

    def update(self) -> dict[str, float]:
        c = self.config
        d = self.storage.arrays()
        obs = torch.from_numpy(self.obs_norm(d["obs"]))
        st = torch.from_numpy(self.state_norm(d["state"]))
        nst = torch.from_numpy(self.state_norm(d["next_state"]))
        a_n = self.to_norm_action(d["actions"])
        actions = torch.from_numpy(a_n.astype(np.float32) if self.continuous else a_n)
        context = torch.from_numpy(d["context"].astype(np.int64))
        with torch.no_grad():
            dist = self.actor.dist_from_features(self.actor.features(obs))
            old_logp = self.actor.log_prob(dist, actions)  # type: ignore[arg-type]
        adv2, targets = self.lambda_targets(d, st, nst)
        # ---- seed eq. 6: risk-weighted efficiency and safety advantages ----
        eta = d["eta"]
        mixed = eta * adv2[:, 0] + (1.0 - eta) * adv2[:, 1]
        adv = torch.from_numpy(((mixed - mixed.mean()) / (mixed.std() + 1e-8)).astype(np.float32))
        stats: dict[str, float] = {}
        for _ in range(c.epochs):
            for mb in self.minibatches(len(adv)):
                loss, stats = self.clipped_surrogate(obs[mb], actions[mb], old_logp[mb],
                                                     adv[mb], context[mb])
                self.step(self.actor_opt, loss, self.actor_opt.param_groups[0]["params"])
                # ---- seed eq. 9-10 and 14: TD(lambda) critic V = f(s) + g(r) ----
                v_loss = self.critic_loss(st[mb], d["risk"][mb.numpy()], targets[mb])
                self.step(self.critic_opt, v_loss, self.critic.parameters())
                stats["value_loss"] = v_loss.item()
        stats.update({"eta_mean": float(eta.mean()), "r_eff_mean": float(d["r_eff"].mean()),
                      "r_safe_mean": float(d["r_safe"].mean())})
        return {**stats, **self.finish_update()}

    def extra_state(self) -> dict[str, Any]:
        return {"potentials": self.potentials.state_dict()}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self.potentials.load_state_dict(state["potentials"])


TOY_OVERRIDES = {"rollout_steps": 64, "gamma": 0.9, "gae_lambda": 0.9,
                 "eta": {"risk_mid": 0.5, "risk_width": 0.1}, "joint_risk_temperature": 5.0}
"""Config overrides of the learnability test on the toy task (its 1500-step budget); the
toy's risks are 0.1 and 0.9, so its eta schedule and temperature are scaled to those."""

ALGORITHM = RARLAC
CONFIG = RARLACConfig

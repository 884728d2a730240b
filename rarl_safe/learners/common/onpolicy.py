"""Shared machinery of the on-policy methods (MAPPO, MAPPO-L, Bi-AC; usable by MACPO):
parameter-shared actor, centralised critic(s), frozen-during-rollout normalisers, rollout
storage, batched preparation of a rollout (old log-probs, values, GAE), minibatching, the
PPO clipped surrogate and the auxiliary context loss. The methods' ``update`` methods use
these pieces and read on one screen each.

Actions: the actor works in normalised units ``a_n = a / half_range`` (``half_range`` =
half the width of the action box; accel -6..3 m/s² -> 4.5) so that one log-std suits every
dimension; the environment clips what falls outside the box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from rarl_safe.learners.base import (
    ActOutput,
    AgentBatch,
    Algorithm,
    CommonConfig,
    EnvSpec,
    Transition,
)
from rarl_safe.learners.common.context import ContextTrainer
from rarl_safe.learners.common.gae import gae
from rarl_safe.learners.common.networks import ContextHead, Critic, make_actor
from rarl_safe.learners.common.normalise import ObsNormaliser, ValueNormaliser
from rarl_safe.learners.common.optim import Adam
from rarl_safe.learners.common.storage import RolloutStorage


@dataclass(frozen=True)
class OnPolicyConfig(CommonConfig):
    rollout_steps: int = 256
    """Environment steps per update (all agents' rows of those steps)."""
    epochs: int = 5
    """Passes over the rollout per update."""
    minibatches: int = 4
    """Minibatches per epoch."""
    lr_actor: float = 3e-4
    """Adam step size of the actor (and the context head)."""
    lr_critic: float = 1e-3
    """Adam step size of the critic(s)."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_ratio: float = 0.2
    """PPO clip range epsilon of the probability ratio."""
    entropy_coef: float = 0.0
    """Entropy bonus weight."""
    max_grad_norm: float = 0.5
    """Global gradient-norm clip."""
    log_std_init: float = -1.0
    """Initial log standard deviation of the Gaussian policy (normalised units)."""
    value_norm: bool = True
    """Critic targets normalised by running mean/std (separate for reward and cost)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.rollout_steps < 1 or self.epochs < 1 or self.minibatches < 1:
            raise ValueError(f"rollout_steps ({self.rollout_steps}), epochs ({self.epochs}) "
                             f"and minibatches ({self.minibatches}) must be >= 1")
        if not 0.0 <= self.gae_lambda <= 1.0 or self.clip_ratio <= 0:
            raise ValueError(f"gae_lambda in [0, 1] and clip_ratio > 0 required, got "
                             f"{self.gae_lambda}, {self.clip_ratio}")


def adam(params: Any, lr: float) -> torch.optim.Adam:
    return Adam(params, lr=lr, eps=1e-5)


class OnPolicyBase(Algorithm):
    """Actor + reward critic (+ cost critic when ``use_cost_critic``) + context head."""

    use_cost_critic = False
    config: OnPolicyConfig

    def __init__(self, config: OnPolicyConfig, env_spec: EnvSpec, *, seed: int,
                 actor_extra_dim: int = 0, critic_extra_dim: int = 0) -> None:
        super().__init__(config, env_spec, seed=seed)
        torch.set_num_threads(config.torch_threads)
        self.gen = torch.Generator().manual_seed(seed)
        self.np_rng = np.random.default_rng(seed)
        es, h = env_spec, config.hidden_sizes
        self.continuous = es.action_type == "continuous"
        half = (np.asarray(es.action_high) - np.asarray(es.action_low)) / 2.0
        self.half_range = half if self.continuous else np.ones(1)
        self.actor = make_actor(es.obs_dim + actor_extra_dim, es.action_type, es.act_dim,
                                es.n_actions, h, self.gen, config.log_std_init)
        self.context_head = ContextHead(self.actor.feature_dim, es.n_contexts, self.gen)
        self.critic = Critic(es.state_dim + critic_extra_dim, h, self.gen)
        self.cost_critic = (Critic(es.state_dim + critic_extra_dim, h, self.gen)
                            if self.use_cost_critic else None)
        self.actor_opt = adam(self.actor.parameters(), config.lr_actor)
        self.context = ContextTrainer(
            self.context_head, self.context_features, lr=config.context_lr,
            epochs=config.context_epochs, minibatch_rows=config.context_minibatch_rows,
            every_steps=config.context_every_steps, coef=config.context_coef, gen=self.gen)
        critics = [*self.critic.parameters()] + (
            [*self.cost_critic.parameters()] if self.cost_critic is not None else [])
        self.critic_opt = adam(critics, config.lr_critic)
        self.obs_norm = ObsNormaliser(es.obs_dim, config.obs_clip)
        self.state_norm = ObsNormaliser(es.state_dim, config.obs_clip)
        self.ret_norm, self.cost_norm = ValueNormaliser(), ValueNormaliser()
        self.storage = RolloutStorage()
        self.updates = 0
        # per-agent running episode costs -> completed agent-episode costs (the dual's J_c)
        self._ep_cost: dict[int, float] = {}
        self._done_costs: list[float] = []

    # ------------------------------------------------------------------ acting
    @property
    def collect_steps(self) -> int:
        return self.config.rollout_steps

    def to_norm_action(self, a: np.ndarray) -> np.ndarray:
        if not self.continuous:
            return np.asarray(a, dtype=np.int64).reshape(-1)
        return np.asarray(a, dtype=np.float64).reshape(len(a), -1) / self.half_range

    def from_norm_action(self, a_n: np.ndarray) -> np.ndarray:
        return a_n * self.half_range if self.continuous else a_n.astype(np.int64)

    @torch.no_grad()
    def act(self, batch: AgentBatch, deterministic: bool = False) -> ActOutput:
        x = torch.from_numpy(self.obs_norm(batch.obs))
        feats = self.actor.net.features_functional(x)
        a = self.actor.act_from_features(feats, self.gen, deterministic)
        return ActOutput(self.from_norm_action(a.numpy().astype(np.float64)))

    def context_features(self, obs: np.ndarray, risk: np.ndarray,
                         extra: np.ndarray | None) -> torch.Tensor:
        """The representation the context head reads: the actor's trunk features."""
        return self.actor.features(torch.from_numpy(self.obs_norm(obs)))

    @torch.no_grad()
    def predict_context(self, batch: AgentBatch) -> np.ndarray:
        feats = self.context_features(batch.obs, batch.risk, None)
        return self.context_head.predict(feats).numpy().astype(np.int64)

    def record(self, tr: Transition) -> None:
        self.record_context(tr)
        self.storage.add_transition(tr)
        for k, c, end in zip(tr.batch.keys.tolist(), tr.costs.tolist(),
                             (tr.terminated | tr.truncated).tolist(), strict=True):
            total = self._ep_cost.get(k, 0.0) + c
            if end:
                self._ep_cost.pop(k, None)
                self._done_costs.append(total)
            else:
                self._ep_cost[k] = total

    def record_context(self, tr: Transition) -> None:
        self.context.record(tr.batch.obs, tr.batch.risk, tr.context,
                            tr.extras.get("lead_in"))

    def ready_to_update(self) -> bool:
        return len(self.storage) >= self.config.rollout_steps

    # ------------------------------------------------------------------ update pieces
    def value_of(self, critic: nn.Module, norm: ValueNormaliser, x: torch.Tensor) -> np.ndarray:
        with torch.no_grad():
            v = critic(x).numpy().astype(np.float64)
        return norm.denormalise(v) if self.config.value_norm else v

    def prepare(self, actor_in: np.ndarray | None = None,
                critic_extra: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, Any]:
        """The rollout as tensors: normalised inputs, actions, old log-probs, reward (and
        cost) advantages and normalised critic targets (eq. of GAE, common/gae.py)."""
        c = self.config
        d = self.storage.arrays()
        obs = self.obs_norm(d["obs"]) if actor_in is None else actor_in
        st, nst = self.state_norm(d["state"]), self.state_norm(d["next_state"])
        if critic_extra is not None:
            st = np.concatenate([st, critic_extra[0]], axis=1).astype(np.float32)
            nst = np.concatenate([nst, critic_extra[1]], axis=1).astype(np.float32)
        out: dict[str, Any] = {"obs": torch.from_numpy(obs), "state": torch.from_numpy(st),
                               "context": torch.from_numpy(d["context"].astype(np.int64))}
        a_n = self.to_norm_action(d["actions"])
        out["actions"] = torch.from_numpy(a_n.astype(np.float32) if self.continuous else a_n)
        with torch.no_grad():
            dist = self.actor.dist_from_features(self.actor.features(out["obs"]))
            out["old_logp"] = self.actor.log_prob(dist, out["actions"])  # type: ignore[arg-type]
        heads = [("adv", "ret_t", self.critic, self.ret_norm, d["rewards"])]
        if self.cost_critic is not None:
            heads.append(("cadv", "cret_t", self.cost_critic, self.cost_norm, d["costs"]))
        for adv_key, tgt_key, critic, norm, sig in heads:
            v = self.value_of(critic, norm, out["state"])
            nv = self.value_of(critic, norm, torch.from_numpy(nst))
            adv, ret = gae(sig, v, nv, d["terminated"], d["next_row"], d["step"], c.gamma,
                           c.gae_lambda)
            if c.value_norm:
                norm.update(ret)
                ret = norm.normalise(ret)
            out[adv_key] = torch.from_numpy(adv.astype(np.float32))
            out[tgt_key] = torch.from_numpy(ret.astype(np.float32))
        out["raw"] = d
        return out

    def minibatches(self, n: int) -> list[torch.Tensor]:
        """A fresh permutation of ``n`` rows split into ``config.minibatches`` parts."""
        perm = torch.randperm(n, generator=self.gen)
        return list(torch.tensor_split(perm, min(self.config.minibatches, max(n, 1))))

    def clipped_surrogate(self, obs: torch.Tensor, actions: torch.Tensor,
                          old_logp: torch.Tensor, adv: torch.Tensor, context: torch.Tensor,
                          actor: nn.Module | None = None,
                          ) -> tuple[torch.Tensor, dict[str, float]]:
        """PPO's clipped surrogate (Schulman et al. 2017, eq. 7) with the joint log-prob,
        minus the entropy bonus; returns (loss, stats). (The context head trains apart, on
        the shared schedule of :mod:`~rarl_safe.learners.common.context`; ``context`` is
        kept for the callers' signature.)"""
        c = self.config
        pi: Any = self.actor if actor is None else actor
        feats = pi.features(obs)
        dist = pi.dist_from_features(feats)
        logp = pi.log_prob(dist, actions)
        ratio = torch.exp(logp - old_logp)
        surr = torch.min(ratio * adv, torch.clamp(ratio, 1 - c.clip_ratio, 1 + c.clip_ratio) * adv)
        ent = pi.entropy(dist).mean()
        loss = -surr.mean() - c.entropy_coef * ent
        kl = (old_logp - logp).mean().item()
        return loss, {"entropy": ent.item(), **self.context.loss_stats(), "approx_kl": kl}

    def step(self, opt: torch.optim.Optimizer, loss: torch.Tensor, params: Any) -> None:
        opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(params, self.config.max_grad_norm)
        opt.step()

    def finish_update(self) -> dict[str, float]:
        """After the epochs: observation statistics of the rollout join the normalisers
        (frozen while collecting, so the stored log-probs stay exact), storage cleared."""
        d = self.storage.arrays()
        self.obs_norm.update(d["obs"])
        self.state_norm.update(d["state"])
        stats = {"rollout_reward_mean": float(d["rewards"].mean()),
                 "rollout_cost_mean": float(d["costs"].mean())}
        self.storage.clear()
        self.updates += 1
        return stats

    def take_episode_costs(self) -> list[float]:
        out, self._done_costs = self._done_costs, []
        return out

    # ------------------------------------------------------------------ state
    def modules(self) -> dict[str, nn.Module]:
        out: dict[str, nn.Module] = {"actor": self.actor, "context_head": self.context_head,
                                     "critic": self.critic}
        if self.cost_critic is not None:
            out["cost_critic"] = self.cost_critic
        return out

    def state_dict(self) -> dict[str, Any]:
        keys = sorted(self._ep_cost)
        return {
            "modules": {k: m.state_dict() for k, m in self.modules().items()},
            "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
            "norms": {"obs": self.obs_norm.state_dict(), "state": self.state_norm.state_dict(),
                      "ret": self.ret_norm.state_dict(), "cost": self.cost_norm.state_dict()},
            "storage": self.storage.state_dict(), "gen": self.gen.get_state(),
            "updates": self.updates,
            "ep_cost_keys": torch.tensor(keys, dtype=torch.int64),
            "ep_cost_vals": torch.tensor([self._ep_cost[k] for k in keys], dtype=torch.float64),
            "done_costs": torch.tensor(self._done_costs, dtype=torch.float64),
            "extra": self.extra_state(), "context": self.context.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for k, m in self.modules().items():
            m.load_state_dict(state["modules"][k])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        for name, norm in (("obs", self.obs_norm), ("state", self.state_norm),
                           ("ret", self.ret_norm), ("cost", self.cost_norm)):
            norm.load_state_dict(state["norms"][name])
        self.storage.load_state_dict(state["storage"])
        self.gen.set_state(state["gen"])
        self.updates = int(state["updates"])
        self._ep_cost = dict(zip(state["ep_cost_keys"].tolist(), state["ep_cost_vals"].tolist(),
                                 strict=True))
        self._done_costs = state["done_costs"].tolist()
        self.load_extra_state(state["extra"])
        self.context.load_state_dict(state["context"])

    def policy_state(self) -> dict[str, Any]:
        return {"modules": {k: m.state_dict() for k, m in self.modules().items()},
                "norms": {"obs": self.obs_norm.state_dict(),
                          "state": self.state_norm.state_dict()}}

    def load_policy_state(self, state: dict[str, Any]) -> None:
        for k, m in self.modules().items():
            m.load_state_dict(state["modules"][k])
        self.obs_norm.load_state_dict(state["norms"]["obs"])
        self.state_norm.load_state_dict(state["norms"]["state"])

    def extra_state(self) -> dict[str, Any]:
        return {}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        return None

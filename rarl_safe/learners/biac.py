"""Bi-AC (Zhang et al. 2020, "Bi-level actor-critic for multi-agent coordination", AAAI):
a Stackelberg (bi-level) actor-critic. The leader commits to ``a_L ~ pi_L(.|o_L)``; the
follower responds with ``a_F ~ pi_F(.|o_F, a_L)`` (its policy conditioned on the leader's
action); centralised critics ``V_L(s)`` and ``V_F(s, a_L)``.

Generalisation to N vehicles (docs/learners/biac.md): every step the live agents are
ordered by position along the road (``AgentBatch.order_key``: distance driven since entering,
larger = ahead) into one chain; the first is the leader, each other agent is the follower of
the agent just ahead of it in the chain, so actions are drawn front to back and every
follower sees the action its predecessor committed to (a chain of bi-level games). Parameters
are shared per role: one leader actor/critic, one follower actor/critic.

Updates: the follower's advantage is estimated against ``V_F(s, a_L)``, the value of its
state given the leader's committed action (the lower level: a best response to ``a_L``); the
leader's against ``V_L(s)`` on rollouts in which the followers respond to its actual action,
so its likelihood-ratio gradient is the gradient of ``E[Q_L(s, a_L, a_F ~ pi_F(.|s, a_L))]``
through the followers' response (the upper level, Bi-AC's leader objective). Actor steps use
PPO's clipped ratio for stability (a choice of this implementation; Bi-AC's actors take plain
policy-gradient steps). GAE bootstraps across role changes with the next row's own critic;
where the rollout is cut or the episode truncated it bootstraps with ``V_L(s')``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from rarl_safe.learners.base import ActOutput, AgentBatch, EnvSpec
from rarl_safe.learners.common.gae import gae
from rarl_safe.learners.common.networks import Critic, make_actor
from rarl_safe.learners.common.onpolicy import OnPolicyBase, OnPolicyConfig


@dataclass(frozen=True)
class BiACConfig(OnPolicyConfig):
    """Bi-AC hyperparameters (all inherited; defaults in configs/biac.toml)."""


class BiAC(OnPolicyBase):
    config: BiACConfig

    def __init__(self, config: BiACConfig, env_spec: EnvSpec, *, seed: int) -> None:
        self.lead_dim = (env_spec.act_dim if env_spec.action_type == "continuous"
                         else env_spec.n_actions) + 1  # the leader's action + "has a leader"
        # base actor/critic = the follower's (conditioned on the leader's action)
        super().__init__(config, env_spec, seed=seed, actor_extra_dim=self.lead_dim,
                         critic_extra_dim=self.lead_dim)
        h = config.hidden_sizes
        self.leader_actor = make_actor(env_spec.obs_dim, env_spec.action_type,
                                       env_spec.act_dim, env_spec.n_actions, h, self.gen,
                                       config.log_std_init)
        self.leader_critic = Critic(env_spec.state_dim, h, self.gen)
        self.actor_opt.add_param_group({"params": list(self.leader_actor.parameters())})
        self.critic_opt.add_param_group({"params": list(self.leader_critic.parameters())})

    def modules(self) -> dict[str, torch.nn.Module]:
        return {**super().modules(), "leader_actor": self.leader_actor,
                "leader_critic": self.leader_critic}

    def encode(self, a_n: np.ndarray) -> np.ndarray:
        """The leader-action input of a follower: normalised action (one-hot if discrete)
        and the flag 1."""
        if self.continuous:
            v = np.asarray(a_n, dtype=np.float32).reshape(-1)
        else:
            v = np.zeros(self.lead_dim - 1, dtype=np.float32)
            v[int(a_n)] = 1.0
        return np.append(v, np.float32(1.0))

    # ---- acting: leader first, then each follower given its predecessor's action ----
    @torch.no_grad()
    def act(self, batch: AgentBatch, deterministic: bool = False) -> ActOutput:
        n = len(batch)
        obs = torch.from_numpy(self.obs_norm(batch.obs))
        order = np.argsort(-np.asarray(batch.order_key, dtype=np.float64), kind="stable")
        lead_in = np.zeros((n, self.lead_dim), dtype=np.float32)
        a_n = np.zeros((n, self.env_spec.act_dim)) if self.continuous else np.zeros(n, np.int64)
        if n == 0:
            return ActOutput(self.from_norm_action(a_n), {"lead_in": lead_in})
        head = int(order[0])
        leader: Any = self.leader_actor
        actor: Any = self.actor
        out = leader.net(obs[head])
        a_n[head] = self._draw(out, leader.log_std.exp() if self.continuous else None,
                               deterministic)
        # followers: the observation part of the first layer for every row in one product,
        # then per agent only its leader-action part and the remaining layers (the chain is
        # sequential by definition), as the modules' own functions (Linear: F.linear, Tanh:
        # torch.tanh; the same values as calling the modules, without their dispatch)
        first, rest = actor.net.trunk[0], list(actor.net.trunk)[1:]
        head_layer = actor.net.head
        assert isinstance(first, torch.nn.Linear) and isinstance(head_layer, torch.nn.Linear)
        layers = [(m.weight, m.bias) if isinstance(m, torch.nn.Linear) else None
                  for m in rest]
        d_obs = self.env_spec.obs_dim
        base = obs @ first.weight[:, :d_obs].T + first.bias
        w_lead = first.weight[:, d_obs:]
        std = actor.log_std.exp() if self.continuous else None
        lead_t = torch.from_numpy(lead_in)
        prev = head
        for r in order[1:].tolist():
            self.encode_into(lead_in[r], a_n[prev])
            h = base[r] + w_lead @ lead_t[r]
            for wb in layers:
                h = torch.tanh(h) if wb is None else F.linear(h, wb[0], wb[1])
            a_n[r] = self._draw(F.linear(h, head_layer.weight, head_layer.bias), std,
                                deterministic)
            prev = r
        return ActOutput(self.from_norm_action(a_n), {"lead_in": lead_in})

    def encode_into(self, row: np.ndarray, a_n: np.ndarray) -> None:
        """:meth:`encode` written into ``row`` (zeros before), without temporaries."""
        if self.continuous:
            row[:-1] = a_n
        else:
            row[int(a_n)] = 1.0
        row[-1] = 1.0

    def _draw(self, out: torch.Tensor, std: torch.Tensor | None,
              deterministic: bool) -> np.ndarray:
        """An action from the head's output (Gaussian mean with the actor's ``std``, or
        categorical logits)."""
        if self.continuous:
            if deterministic:
                return out.numpy()
            noise = torch.randn(out.shape, generator=self.gen)
            assert std is not None
            return (out + std * noise).numpy()
        if deterministic:
            return np.asarray(int(out.argmax()))
        return np.asarray(int(torch.multinomial(torch.softmax(out, -1), 1, generator=self.gen)))

    def context_features(self, obs: np.ndarray, risk: np.ndarray,
                         extra: np.ndarray | None) -> torch.Tensor:
        """Each row's own actor: the leader's trunk on leader rows, the follower's (with its
        leader's action) on follower rows; ``extra`` = the rows' ``lead_in``."""
        x = torch.from_numpy(self.obs_norm(obs))
        lead = self.leader_actor.features(x)
        if extra is None:
            return lead
        lead_in = torch.from_numpy(np.asarray(extra, dtype=np.float32))
        fol = self.actor.features(torch.cat([x, lead_in], dim=1))
        return torch.where((lead_in[:, -1] > 0.5)[:, None], fol, lead)

    @torch.no_grad()
    def predict_context(self, batch: AgentBatch) -> np.ndarray:
        # the chain's deterministic actions give each follower its leader's action
        lead_in = self.act(batch, deterministic=True).extras["lead_in"]
        feats = self.context_features(batch.obs, batch.risk, lead_in)
        return self.context_head.predict(feats).numpy().astype(np.int64)

    def update(self) -> dict[str, float]:
        c = self.config
        d = self.storage.arrays()
        lead_in = d["x_lead_in"].astype(np.float32)
        fol = torch.from_numpy(lead_in[:, -1] > 0.5)
        obs = torch.from_numpy(self.obs_norm(d["obs"]))
        obs_f = torch.cat([obs, torch.from_numpy(lead_in)], dim=1)
        st = torch.from_numpy(self.state_norm(d["state"]))
        st_f = torch.cat([st, torch.from_numpy(lead_in)], dim=1)
        a_n = self.to_norm_action(d["actions"])
        acts = torch.from_numpy(a_n.astype(np.float32) if self.continuous else a_n)
        ctx = torch.from_numpy(d["context"].astype(np.int64))
        with torch.no_grad():  # behaviour log-probs of the stored actions, per role
            old_logp = torch.where(fol, self._logp(self.actor, obs_f, acts),
                                   self._logp(self.leader_actor, obs, acts))
        # ---- values: V_F(s, a_L) on follower rows, V_L(s) on leader rows; GAE ----
        v = np.where(fol.numpy(), self.value_of(self.critic, self.ret_norm, st_f),
                     self.value_of(self.leader_critic, self.ret_norm, st))
        nxt = d["next_row"]
        boot = self.value_of(self.leader_critic, self.ret_norm,
                             torch.from_numpy(self.state_norm(d["next_state"])))
        nv = np.where(nxt >= 0, v[np.maximum(nxt, 0)], boot)
        adv_np, ret = gae(d["rewards"], v, nv, d["terminated"], nxt, d["step"], c.gamma,
                          c.gae_lambda)
        if c.value_norm:
            self.ret_norm.update(ret)
            ret = self.ret_norm.normalise(ret)
        adv, tgt = torch.from_numpy(adv_np.astype(np.float32)), torch.from_numpy(
            ret.astype(np.float32))
        for role in (fol, ~fol):  # advantages normalised within each role
            if int(role.sum()) > 1:
                adv[role] = (adv[role] - adv[role].mean()) / (adv[role].std() + 1e-8)
        stats: dict[str, float] = {}
        for _ in range(c.epochs):
            for mb in self.minibatches(len(adv)):
                f, lead = mb[fol[mb]], mb[~fol[mb]]
                # ---- lower level (follower | a_L) and upper level (leader) actor steps ----
                loss = obs.new_zeros(())
                for rows, pi, x in ((f, self.actor, obs_f), (lead, self.leader_actor, obs)):
                    if len(rows):
                        part, stats = self.clipped_surrogate(x[rows], acts[rows], old_logp[rows],
                                                             adv[rows], ctx[rows], actor=pi)
                        loss = loss + part * len(rows) / len(mb)
                params = [p for g in self.actor_opt.param_groups for p in g["params"]]
                self.step(self.actor_opt, loss, params)
                # ---- centralised critics V_F(s, a_L) and V_L(s) ----
                v_loss = obs.new_zeros(())
                if len(f):
                    v_loss = v_loss + (self.critic(st_f[f]) - tgt[f]).pow(2).sum()
                if len(lead):
                    v_loss = v_loss + (self.leader_critic(st[lead]) - tgt[lead]).pow(2).sum()
                v_loss = 0.5 * v_loss / len(mb)
                params = [p for g in self.critic_opt.param_groups for p in g["params"]]
                self.step(self.critic_opt, v_loss, params)
                stats["value_loss"] = v_loss.item()
        return {**stats, **self.finish_update(), "follower_share": float(fol.float().mean())}

    @staticmethod
    def _logp(pi: Any, x: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        result: torch.Tensor = pi.log_prob(pi.dist_from_features(pi.features(x)), acts)
        return result


ALGORITHM = BiAC
#: Overrides for the toy learnability task (tests/learners/test_learnability.py): a short
#: horizon suits its one-step structure.
TOY_OVERRIDES = {"rollout_steps": 64, "lr_actor": 1e-3, "gamma": 0.9, "gae_lambda": 0.9}
CONFIG = BiACConfig

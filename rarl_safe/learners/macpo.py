"""MACPO (Gu et al. 2023, "Safe multi-agent reinforcement learning for multi-robot control",
Algorithm MACPO): CPO trust-region steps (Achiam et al. 2017) with the cost constraint,
agents updated sequentially in a random order with the HAPPO correction factor (Kuba et al.
2022, "Trust region policy optimisation in multi-agent reinforcement learning").

Under parameter sharing (the trainer's only option: vehicles enter and leave, so there is no
fixed agent to own a network) "agents updated sequentially" is read as follows
(docs/learners/macpo.md):

* each update, the agents (run-unique keys) of the rollout are shuffled and split into
  ``agent_groups`` groups; the groups are updated one after another, each with one CPO step
  of the shared parameters computed from that group's own samples only;
* the HAPPO factor of a row at env step ``t`` is ``M_t = prod_j pi_new(a_j|o_j) /
  pi_old(a_j|o_j)`` over the rows ``j`` of the groups already updated at the same step ``t``
  (``pi_new`` = the shared policy right after that group's step), detached, clipped to
  ``[1 / (1 + happo_clip), 1 + happo_clip]`` (a product over every row of a step can
  otherwise explode or vanish, with tens of agents per step), multiplying the group's reward
  and cost advantages (Kuba et al. 2022, eq. 11 / MACPO eq. 9);
* the constraint value of group ``k`` is that of the joint policy so far:
  ``c_k = c + mean_k((M rho - 1) A_c)`` at the start of its step, ``c`` the measured
  per-step constraint value below. Later groups' steps move the shared parameters of earlier
  groups too; that coupling is what sharing costs, and is small because every step stays in
  the KL trust region.

CPO pieces (``common/trust_region.py``): the reward surrogate ``L_r = mean(M rho A_r)``
(``A_r`` standardised), the cost surrogate ``L_c = mean(M rho A_c)`` (``A_c`` centred, not
scaled: its units are those of ``c``), their gradients ``g``, ``b`` at the current
parameters, ``H^-1 g`` and ``H^-1 b`` by conjugate gradient on the Fisher-vector product of
the mean KL, the case analysis (including the infeasible recovery step) and the backtracking
line search on KL and both surrogates. ``c = (J_c - d) / L`` is the per-step constraint
value (as the CPO authors' code): ``J_c`` the mean cost of the agent-episodes completed
since the last update, ``L`` their mean length (before any completes: the rollout's mean
per-step cost minus ``d`` over the mean agent rows per key).

The context head (contract C2) is trained on the actor's features, detached, on the schedule
every method shares (:mod:`rarl_safe.learners.common.context`): an Adam step on the trunk
would move the policy outside the trust region.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import Tensor

from rarl_safe.learners.base import EnvSpec, Transition
from rarl_safe.learners.common.onpolicy import OnPolicyBase, OnPolicyConfig
from rarl_safe.learners.common.trust_region import (
    CASE_FEASIBLE_ACTIVE,
    backtracking_line_search,
    conjugate_gradient,
    cpo_step,
    fisher_vector_product,
    flat_grad,
    flat_params,
    set_flat_params,
)


@dataclass(frozen=True)
class MACPOConfig(OnPolicyConfig):
    """MACPO hyperparameters (defaults in configs/macpo.toml). Of the inherited fields,
    ``epochs``/``minibatches``/``lr_critic``/``max_grad_norm`` drive the critics,
    ``lr_actor`` the context head; ``clip_ratio`` and ``entropy_coef`` are not used."""

    max_kl: float = 0.02
    """Trust-region radius delta: bound on the mean KL(pi_old || pi_new) of one CPO step."""
    cg_iters: int = 10
    """Conjugate-gradient iterations for H^-1 g and H^-1 b."""
    cg_damping: float = 0.1
    """Damping added to the Fisher matrix (H + damping I) for a well-conditioned solve."""
    backtrack_coeff: float = 0.8
    """Line-search shrink factor of the step per try."""
    max_backtracks: int = 10
    """Line-search tries before the step is rejected (parameters kept)."""
    agent_groups: int = 2
    """Agent groups updated sequentially per update (random order, HAPPO factor)."""
    happo_clip: float = 0.5
    """The HAPPO factor M is clipped to [1 / (1 + happo_clip), 1 + happo_clip]."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.max_kl <= 0 or self.cg_damping < 0:
            raise ValueError(f"max_kl must be > 0 and cg_damping >= 0, got {self.max_kl}, "
                             f"{self.cg_damping}")
        if self.cg_iters < 1 or self.max_backtracks < 1 or self.agent_groups < 1:
            raise ValueError(f"cg_iters ({self.cg_iters}), max_backtracks "
                             f"({self.max_backtracks}) and agent_groups "
                             f"({self.agent_groups}) must be >= 1")
        if self.happo_clip <= 0:
            raise ValueError(f"happo_clip must be > 0, got {self.happo_clip}")
        if not 0.0 < self.backtrack_coeff < 1.0:
            raise ValueError(f"backtrack_coeff must be in (0, 1), got {self.backtrack_coeff}")


class MACPO(OnPolicyBase):
    use_cost_critic = True
    config: MACPOConfig

    def __init__(self, config: MACPOConfig, env_spec: EnvSpec, *, seed: int) -> None:
        super().__init__(config, env_spec, seed=seed)
        self._ep_len: dict[int, int] = {}
        self._done_lens: list[int] = []
        self.last_c = float("nan")

    def record(self, tr: Transition) -> None:
        super().record(tr)
        for k, end in zip(tr.batch.keys.tolist(), (tr.terminated | tr.truncated).tolist(),
                          strict=True):
            n = self._ep_len.get(k, 0) + 1
            if end:
                self._ep_len.pop(k, None)
                self._done_lens.append(n)
            else:
                self._ep_len[k] = n

    def _constraint_value(self, raw: dict[str, np.ndarray]) -> float:
        """Per-step constraint value c = (J_c - d) / L (module docstring)."""
        costs, lens = self.take_episode_costs(), self._done_lens
        self._done_lens = []
        if costs and lens:
            return (float(np.mean(costs)) - self.config.cost_limit) / float(np.mean(lens))
        rows_per_agent = len(raw["keys"]) / max(len(np.unique(raw["keys"])), 1)
        return float(raw["costs"].mean()) - self.config.cost_limit / rows_per_agent

    def _dist(self, obs: Tensor) -> Any:
        return self.actor.dist_from_features(self.actor.features(obs))

    def _kl(self, old: Any, new: Any) -> Tensor:
        kl = torch.distributions.kl_divergence(old, new)
        return (kl.sum(-1) if self.continuous else kl).mean()

    def update(self) -> dict[str, float]:
        c = self.config
        b = self.prepare()
        raw = b["raw"]
        assert self.cost_critic is not None
        c_value = self._constraint_value(raw)
        self.last_c = c_value
        adv_r = (b["adv"] - b["adv"].mean()) / (b["adv"].std() + 1e-8)
        adv_c = b["cadv"] - b["cadv"].mean()
        # ---- random order of agent groups (HAPPO / MACPO Algorithm 1, line 6) ----
        keys = np.unique(raw["keys"])
        perm = torch.randperm(len(keys), generator=self.gen).numpy()
        groups = np.array_split(keys[perm], min(c.agent_groups, len(keys)))
        step_of_row = raw["step"]
        log_m = np.zeros(int(step_of_row.max()) + 1)  # log HAPPO factor per env step
        stats: dict[str, float] = {"c": c_value}
        cases, accepted, kls = [], [], []
        for group in groups:
            rows = np.flatnonzero(np.isin(raw["keys"], group))
            rows_t = torch.from_numpy(rows)
            obs, act, old_logp = b["obs"][rows_t], b["actions"][rows_t], b["old_logp"][rows_t]
            m = torch.from_numpy(happo_factor(log_m[step_of_row[rows]], c.happo_clip)).float()
            # constraint value of the joint policy so far: c + mean((M rho - 1) A_c)
            case, ok, kl = self._cpo_group_step(obs, act, old_logp, m * adv_r[rows_t],
                                                m * adv_c[rows_t],
                                                c_value - float(adv_c[rows_t].mean()))
            cases.append(case)
            accepted.append(float(ok))
            kls.append(kl)
            # ---- HAPPO factor: this group's new/old ratios join M at their env steps ----
            with torch.no_grad():
                new_logp = self.actor.log_prob(self._dist(obs), act)
            np.add.at(log_m, step_of_row[rows], (new_logp - old_logp).double().numpy())
        # ---- reward and cost critics on the rollout ----
        for _ in range(c.epochs):
            for mb in self.minibatches(len(adv_r)):
                v_loss = 0.5 * ((self.critic(b["state"][mb]) - b["ret_t"][mb]).pow(2).mean()
                                + (self.cost_critic(b["state"][mb])
                                   - b["cret_t"][mb]).pow(2).mean())
                self.step(self.critic_opt, v_loss, self.critic_opt.param_groups[0]["params"])
                stats["value_loss"] = v_loss.item()
        stats.update(self.context.loss_stats())
        stats.update({"cpo_case_mean": float(np.mean(cases)),
                      "cpo_infeasible_groups": float(np.sum(np.asarray(cases) <= 1)),
                      "line_search_accepted": float(np.mean(accepted)),
                      "kl": float(np.mean(kls)),
                      "happo_log_factor_abs_mean": float(np.abs(log_m).mean()),
                      "happo_clipped_share": float(np.mean(
                          np.abs(log_m) > np.log1p(c.happo_clip)))})
        return {**stats, **self.finish_update()}

    def _cpo_group_step(self, obs: Tensor, act: Tensor, old_logp: Tensor, a_r: Tensor,
                        a_c: Tensor, c_offset: float) -> tuple[int, bool, float]:
        """One CPO step of the shared actor on one group's rows (advantages already carry
        the HAPPO factor); ``c_offset + L_c(theta_k)`` is the group's constraint value.
        Returns (CPO case, line search accepted, KL of the accepted step)."""
        c = self.config
        params = list(self.actor.parameters())

        def surrogates() -> tuple[Tensor, Tensor, Any]:
            dist = self._dist(obs)
            ratio = torch.exp(self.actor.log_prob(dist, act) - old_logp)
            return (ratio * a_r).mean(), (ratio * a_c).mean(), dist

        # ---- CPO eq. 10: gradients of both surrogates, KL Hessian at theta_k ----
        l_r, l_c, dist_k = surrogates()
        g = flat_grad(l_r, params, retain_graph=True)
        b = flat_grad(l_c, params, retain_graph=True)
        old_dist = _detached(dist_k, self.continuous)
        fvp = fisher_vector_product(self._kl(old_dist, dist_k), params, damping=c.cg_damping)
        c_k = c_offset + float(l_c.detach())
        step = cpo_step(g, b, c_k, c.max_kl,
                        lambda v: conjugate_gradient(fvp, v, iters=c.cg_iters))
        # ---- CPO section 6.3: backtracking line search on KL and both surrogates ----
        theta_k, lr0, lc0 = flat_params(params), float(l_r.detach()), float(l_c.detach())

        def evaluate(frac: float) -> tuple[float, float, float]:
            set_flat_params(params, theta_k + frac * step.direction)
            with torch.no_grad():
                l_r, l_c, dist = surrogates()
                return float(self._kl(old_dist, dist)), float(l_r) - lr0, float(l_c) - lc0

        ls = backtracking_line_search(
            evaluate, max_kl=c.max_kl, c=c_k,
            require_reward_gain=step.dual.case >= CASE_FEASIBLE_ACTIVE,
            backtrack_coeff=c.backtrack_coeff, max_backtracks=c.max_backtracks)
        set_flat_params(params, theta_k + ls.fraction * step.direction)
        return step.dual.case, ls.accepted, ls.kl if ls.accepted else 0.0

    def extra_state(self) -> dict[str, Any]:
        keys = sorted(self._ep_len)
        return {"ep_len_keys": torch.tensor(keys, dtype=torch.int64),
                "ep_len_vals": torch.tensor([self._ep_len[k] for k in keys], dtype=torch.int64),
                "done_lens": torch.tensor(self._done_lens, dtype=torch.int64),
                "last_c": self.last_c}

    def load_extra_state(self, state: dict[str, Any]) -> None:
        self._ep_len = dict(zip(state["ep_len_keys"].tolist(), state["ep_len_vals"].tolist(),
                                strict=True))
        self._done_lens = state["done_lens"].tolist()
        self.last_c = float(state["last_c"])


def happo_factor(log_m: np.ndarray, clip: float) -> np.ndarray:
    """``M = exp(sum of log-ratios)`` clipped to ``[1 / (1 + clip), 1 + clip]``."""
    bound = float(np.log1p(clip))
    return np.exp(np.clip(np.asarray(log_m, dtype=np.float64), -bound, bound))


def _detached(dist: Any, continuous: bool) -> Any:
    if continuous:
        return torch.distributions.Normal(dist.mean.detach(), dist.stddev.detach())
    return torch.distributions.Categorical(logits=dist.logits.detach())


TOY_OVERRIDES = {"rollout_steps": 64, "gamma": 0.9, "gae_lambda": 0.9}
"""Config overrides of the learnability test on the toy task (its 1500-step budget)."""

ALGORITHM = MACPO
CONFIG = MACPOConfig

"""Fitting a method's networks to demonstrations (``rarl-safe train --init DIR``;
docs/learners/imitation.md).

The demonstrations (:class:`Demos`, written by ``rarl-safe pretrain``) are agent-steps with
the expert's action as the label. :func:`warm_start` fits any of the six methods to them:

* normalisers: the observation (and centralised state) normalisers take the demos' statistics;
* actors, behaviour cloning: a Gaussian actor's mean is regressed on the expert's normalised
  action (mean squared error) and its log-std set to ``WARM_LOG_STD`` (-2: a standard
  deviation of 0.6 m/s² on the acceleration, and a lane-change component that crosses the
  +-0.5 threshold about once in 4,000 steps instead of one step in five at the default
  start -1, whose random lane changes undo a clone within a few hundred RL steps), a
  categorical actor by cross-entropy on the expert's discretised action; Bi-AC
  fits its leader actor on every row and its follower actor on the follower rows with the
  expert's action of each row's predecessor in the chain as the leader input;
* critics, regression on the discounted Monte-Carlo returns of the demos (reward, and cost
  where a method has a cost critic; RARL-AC's two channels on the returns of ``R_eff`` and
  ``R_safe``), in the critics' normalised units;
* DRARL's Q-network: the expert's discretised action made the greedy one by a large-margin
  loss (Hester et al. 2018, DQfD: ``max_a [Q(s, a) + 0.8 [a != a_E]] - Q(s, a_E)``) plus a
  Huber regression of ``Q(s, a_E)`` on the return of the eq. 2 reward; the target network is
  then copied.

Optimisers get fresh state afterwards only implicitly (the fitting uses its own Adam), so an
RL run starts from the fitted parameters with its own optimiser untouched.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from rarl_safe.learners.base import Algorithm
from rarl_safe.learners.common.optim import Adam
from rarl_safe.learners.rollout import centralised

DEMOS_FILE = "demos.npz"
WARM_LOG_STD = -2.0
MARGIN = 0.8


@dataclass
class Demos:
    """Agent-steps in the order collected (one env step's rows contiguous)."""

    obs: np.ndarray
    risk: np.ndarray
    keys: np.ndarray
    step: np.ndarray
    order_key: np.ndarray
    action: np.ndarray
    """(R, 2) the expert's [accel m/s², lane change] at the row's state."""
    action_discrete: np.ndarray
    """(R,) the expert's action in the discrete layout."""
    rewards: np.ndarray
    reward_terms: np.ndarray
    costs: np.ndarray
    done: np.ndarray
    context: np.ndarray
    base_action: np.ndarray | None = None
    """(R, 2) idm's command at the row's state (the base of ``action_base = 'idm'``; NaN where
    there is none, e.g. the toy task); None in demonstrations written before it existed."""

    def save(self, path: Path) -> None:
        tmp = path.with_name(f".{path.name}.tmp.npz")
        np.savez_compressed(tmp, **{k: v for k, v in self.__dict__.items() if v is not None})
        tmp.replace(path)

    @classmethod
    def load(cls, path: Path) -> Demos:
        with np.load(path) as f:
            return cls(**{k: f[k] for k in cls.__dataclass_fields__ if k in f.files})

    def policy_actions(self, action_base: str) -> tuple[np.ndarray, np.ndarray]:
        """The labels in a method's action layout: the expert's command (``'none'``) or its
        correction to idm's command (``'idm'``, :mod:`rarl_safe.learners.residual`);
        continuous (R, 2) and discrete (R,) (the largest acceleration level not above)."""
        if action_base == "none":
            return self.action, self.action_discrete
        from rarl_safe.learners.residual import residual_target

        if self.base_action is None or not np.isfinite(self.base_action).all():
            raise ValueError("these demonstrations hold no idm base action (written before "
                             "action_base existed, or the toy task): rerun `rarl-safe "
                             "pretrain` to train with action_base = 'idm'")
        res = residual_target(self.action, self.base_action)
        from scenarios.env import DEFAULT_ACCEL_LEVELS_MPS2

        levels = np.asarray(DEFAULT_ACCEL_LEVELS_MPS2)
        below = levels[None, :] <= res[:, :1] + 1e-9
        level = np.where(below.any(axis=1),
                         np.where(below, np.arange(len(levels))[None, :], -1).max(axis=1),
                         int(np.argmin(levels)))
        lc = np.clip(np.rint(res[:, 1]), -1, 1).astype(np.int64)
        return res, (3 * level + lc + 1).astype(np.int64)

    def states(self) -> np.ndarray:
        """Centralised states ``[own obs, mean obs of the step's rows]``."""
        out = np.zeros((len(self.obs), 2 * self.obs.shape[1]), dtype=np.float32)
        for s in np.unique(self.step):
            rows = np.flatnonzero(self.step == s)
            out[rows] = centralised(self.obs[rows])
        return out

    def returns(self, signal: np.ndarray, gamma: float) -> np.ndarray:
        """Discounted return of ``signal`` along each agent's rows (cut at its last row)."""
        out = np.zeros(len(signal))
        nxt: dict[int, float] = {}
        for r in range(len(signal) - 1, -1, -1):
            k = int(self.keys[r])
            g = 0.0 if self.done[r] else nxt.get(k, 0.0)
            out[r] = float(signal[r]) + gamma * g
            nxt[k] = out[r]
        return out


def _fit(params: list[torch.nn.Parameter], loss_fn: Any, n: int, epochs: int,
         gen: torch.Generator, lr: float = 1e-3, batch: int = 256) -> float:
    opt = Adam(params, lr=lr)
    last = float("nan")
    for _ in range(epochs):
        for mb in torch.split(torch.randperm(n, generator=gen), batch):
            loss = loss_fn(mb)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 1.0)
            opt.step()
            last = float(loss.item())
    return last


def _bc_actor(actor: Any, x: torch.Tensor, target: torch.Tensor, continuous: bool,
              epochs: int, gen: torch.Generator) -> float:
    """Behaviour cloning of one actor (mean regression or cross-entropy)."""
    head_params = [p for n, p in actor.named_parameters() if n != "log_std"]
    if continuous:
        with torch.no_grad():
            actor.log_std.fill_(WARM_LOG_STD)
        if not bool(target.any()):
            # every label is a zero correction (action_base 'idm', idm expert): the exact
            # solution is a zero output layer (residual policy learning starts there, Silver
            # et al. 2018); a fitted near-zero output perturbs idm off the demo states
            with torch.no_grad():
                actor.net.head.weight.zero_()
                actor.net.head.bias.zero_()
            return 0.0

    def loss(mb: torch.Tensor) -> torch.Tensor:
        dist = actor.dist_from_features(actor.features(x[mb]))
        if continuous:
            return F.mse_loss(dist.mean, target[mb])
        return F.cross_entropy(dist.logits, target[mb].long())

    return _fit(head_params, loss, len(x), epochs, gen)


def _fit_value(critic: Any, x: torch.Tensor, norm: Any, ret: np.ndarray, epochs: int,
               gen: torch.Generator, value_norm: bool) -> float:
    if value_norm:
        norm.update(ret)
        ret = norm.normalise(ret)
    y = torch.from_numpy(ret.astype(np.float32))
    return _fit(list(critic.parameters()), lambda mb: F.mse_loss(critic(x[mb]), y[mb]),
                len(x), epochs, gen)


def lead_inputs(algo: Any, d: Demos, a_n: np.ndarray) -> np.ndarray:
    """Bi-AC's follower input per row: the encoded expert action of the agent ahead."""
    out = np.zeros((len(d.obs), algo.lead_dim), dtype=np.float32)
    for s in np.unique(d.step):
        rows = np.flatnonzero(d.step == s)
        order = rows[np.argsort(-d.order_key[rows], kind="stable")]
        for prev, r in zip(order[:-1].tolist(), order[1:].tolist(), strict=True):
            out[r] = algo.encode(a_n[prev])
    return out


def warm_start(algo: Algorithm, d: Demos, *, epochs: int = 20) -> dict[str, float]:
    """Fit ``algo`` to the demonstrations (module docstring); returns the final losses."""
    from rarl_safe.learners.biac import BiAC
    from rarl_safe.learners.common.onpolicy import OnPolicyBase
    from rarl_safe.learners.rarl.drarl import DRARL
    from rarl_safe.learners.rarl.rarl_ac import RARLAC
    from rarl_safe.learners.rarl.shaping import env_weights, risk_weighted_reward, split_reward

    c: Any = algo.config
    gen = torch.Generator().manual_seed(algo.seed + 7)
    if len(d.obs) == 0:
        raise ValueError("the demonstrations are empty")
    if d.obs.shape[1] != algo.env_spec.obs_dim:
        raise ValueError(f"demonstrations have observations of size {d.obs.shape[1]}, the "
                         f"method's environment {algo.env_spec.obs_dim}: pretrain on the same "
                         "scenario family")
    r_eff, r_safe = split_reward(d.rewards, d.reward_terms, d.costs,
                                 cost_weight=float(getattr(c, "cost_weight", 1.0)),
                                 weights=env_weights(algo.env_spec.reward_weights))
    out: dict[str, float] = {"rows": float(len(d.obs))}
    if isinstance(algo, DRARL):
        algo.obs_norm.update(d.obs)
        s = algo.augmented(d.obs, d.risk)
        a_disc = d.policy_actions(c.action_base)[1]
        a = torch.from_numpy(a_disc.astype(np.int64))
        g = d.returns(risk_weighted_reward(r_eff, r_safe, c.eta(d.risk)), c.gamma)
        y = torch.from_numpy(g.astype(np.float32))

        def q_loss(mb: torch.Tensor) -> torch.Tensor:
            q = algo.q(s[mb])[0]
            q_e = q.gather(1, a[mb][:, None]).squeeze(1)
            margin = torch.full_like(q, MARGIN).scatter(1, a[mb][:, None], 0.0)
            return ((q + margin).max(1).values - q_e).mean() + F.huber_loss(q_e, y[mb])

        out["q_loss"] = _fit(list(algo.q.parameters()), q_loss, len(s), epochs, gen)
        algo.q_target.load_state_dict(algo.q.state_dict())
        with torch.no_grad():
            greedy = algo.q(s)[0].argmax(-1).numpy()
        out["greedy_match"] = float(np.mean(greedy == a_disc))
        return out
    assert isinstance(algo, OnPolicyBase)
    algo.obs_norm.update(d.obs)
    st_raw = d.states()
    algo.state_norm.update(st_raw)
    obs = torch.from_numpy(algo.obs_norm(d.obs))
    st = torch.from_numpy(algo.state_norm(st_raw))
    act_c, act_d = d.policy_actions(c.action_base)
    if algo.continuous:
        a_n = algo.to_norm_action(act_c)
        target = torch.from_numpy(a_n.astype(np.float32))
    else:
        a_n = act_d.astype(np.int64)
        target = torch.from_numpy(a_n)
    if isinstance(algo, BiAC):
        lead = lead_inputs(algo, d, a_n)
        fol = lead[:, -1] > 0.5
        out["bc_leader"] = _bc_actor(algo.leader_actor, obs, target, algo.continuous, epochs,
                                     gen)
        x_f = torch.cat([obs, torch.from_numpy(lead)], 1)
        idx = torch.from_numpy(np.flatnonzero(fol))
        if len(idx):
            out["bc_follower"] = _bc_actor(algo.actor, x_f[idx], target[idx], algo.continuous,
                                           epochs, gen)
        g = d.returns(d.rewards, c.gamma)
        if c.value_norm:  # one normaliser for both roles' critics (as Bi-AC's update)
            algo.ret_norm.update(g)
            g = algo.ret_norm.normalise(g)
        st_f = torch.cat([st, torch.from_numpy(lead)], 1)
        for name, critic, x in (("value_leader", algo.leader_critic, st),
                                ("value_follower", algo.critic, st_f)):
            out[name] = _fit_value(critic, x, algo.ret_norm, g, epochs, gen, False)
        return out
    out["bc"] = _bc_actor(algo.actor, obs, target, algo.continuous, epochs, gen)
    if isinstance(algo, RARLAC):
        tgt = []
        for sig, norm in ((r_eff, algo.ret_norm), (r_safe, algo.cost_norm)):
            g = d.returns(sig, c.gamma)
            if c.value_norm:
                norm.update(g)
                g = norm.normalise(g)
            tgt.append(g)
        y2 = torch.from_numpy(np.stack(tgt, 1).astype(np.float32))
        risk = d.risk
        out["value"] = _fit(list(algo.critic.parameters()),
                            lambda mb: algo.critic_loss(st[mb], risk[mb.numpy()], y2[mb]),
                            len(st), epochs, gen)
        return out
    out["value"] = _fit_value(algo.critic, st, algo.ret_norm, d.returns(d.rewards, c.gamma),
                              epochs, gen, c.value_norm)
    if algo.cost_critic is not None:
        out["cost_value"] = _fit_value(algo.cost_critic, st, algo.cost_norm,
                                       d.returns(d.costs, c.gamma), epochs, gen, c.value_norm)
    return out


def load_demos(init_dir: Path) -> Demos:
    path = Path(init_dir) / DEMOS_FILE
    if not path.exists():
        raise FileNotFoundError(f"no demonstrations at {path}: run `rarl-safe pretrain ... "
                                f"--out {init_dir}` first (or pass --init none)")
    return Demos.load(path)

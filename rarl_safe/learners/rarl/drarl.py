"""DRARL: the seed's value-based risk-adaptive RL (docs/learners/rarl.md).

* Risk-augmented state (seed eq. 1): ``S_t = (s_t, r_t)``: the normalised observation with
  the agent's posterior risk ``r_t`` appended (the shielded wrapper already puts the risk
  in the observation's last column; appending it again makes eq. 1 hold whatever the
  wrapper does, at the price of one duplicated input).
* Reward (seed eq. 2): ``eta(r_t) R_eff + (1 - eta(r_t)) R_safe`` (:mod:`.shaping`), eta of
  the current posterior, so the reward is a function of ``(S_t, a_t, S_t+1)`` (Markov in
  the augmented state; a smoothed risk, which depends on the agent's history, would make
  the same state-action pay differently; it learned worse on the toy task,
  docs/learners/rarl.md).
* Running risk estimate (seed): ``rbar <- rbar + beta (r - rbar)`` per agent, advanced once
  per acting step; it drives the exploration (eq. 11), which so does not flicker with one
  noisy posterior.
* Exploration (seed eq. 11): epsilon-greedy whose probability rises with the agent's running
  risk along a logistic: ``eps(rbar) = eps_t + (1 - eps_t) eps_risk_gain sigma((rbar -
  risk_mid) / risk_width)`` (``sigma`` the logistic function, midpoint and width those of the
  calibrated eta schedule, so exploration moves over the risks actually seen); ``eps_t``
  decays linearly from ``eps_start`` to ``eps_end`` over ``eps_decay_steps`` env steps.
  ``explore_schedule = "risk-decreasing"`` keeps the earlier reversal, ``eps_floor + (eps_t -
  eps_floor)(1 - rbar)`` (an agent in danger explores less), as a measured option
  (docs/learners/rarl.md).
* Target (seed): ``y = R + gamma (1 - d)(1 - r') max_a' Q_target(S', a')`` with ``d`` the
  termination flag and ``r'`` the posterior risk of the next state. Reading: ``r'`` acts as
  a soft termination probability, the chance that the episode ends in a crash from ``S'``,
  so the continuation value is expected over survival; a truncated episode bootstraps.
* Replay buffer (uniform), Huber loss, Adam, soft target update ``theta' <- tau theta +
  (1 - tau) theta'`` after every gradient step.
* Convergence check: the batch mean of ``max_a Q`` is tracked per update; DRARL reports
  ``converged = 1`` once its spread over the last ``convergence_window`` updates is below
  ``convergence_tol`` x (1 + |mean|), and the env step when that first happened. It does
  not stop training: the run's budget is the RunSpec's.
* Context head on the Q-network's trunk features, detached, on the schedule every method
  shares (:mod:`rarl_safe.learners.common.context`; it used to add its cross-entropy to every
  TD step, about 6x the head steps per sample of the PPO family).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch
import torch.nn.functional as F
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
from rarl_safe.learners.common.networks import MLP, ContextHead
from rarl_safe.learners.common.normalise import ObsNormaliser
from rarl_safe.learners.common.optim import Adam
from rarl_safe.learners.rarl.replay import ReplayBuffer
from rarl_safe.learners.rarl.shaping import (
    EtaSchedule,
    RunningRisk,
    env_weights,
    risk_weighted_reward,
    split_reward,
)


@dataclass(frozen=True)
class DRARLConfig(CommonConfig):
    """DRARL hyperparameters (defaults in configs/drarl.toml)."""

    lr: float = 1e-3
    """Adam step size of the Q-network (and the context head)."""
    buffer_size: int = 50_000
    """Replay capacity in agent-steps."""
    batch_size: int = 128
    """Agent-steps per gradient step."""
    learning_starts: int = 500
    """Env steps collected before the first update."""
    train_every: int = 4
    """Env steps between updates."""
    gradient_steps: int = 2
    """Gradient steps per update."""
    tau: float = 0.01
    """Soft target update rate."""
    eps_start: float = 1.0
    """Exploration probability at the start (risk 0)."""
    eps_end: float = 0.05
    """Exploration probability after the decay (risk 0)."""
    eps_decay_steps: int = 5_000
    """Env steps of the linear decay from eps_start to eps_end."""
    eps_floor: float = 0.01
    """Exploration probability at risk 1 of the ``risk-decreasing`` schedule (eq. 11)."""
    explore_schedule: str = "logistic"
    """'logistic' (the seed's eq. 11: exploration rises with risk) or 'risk-decreasing'."""
    eps_risk_gain: float = 0.3
    """Share of the remaining probability ``1 - eps_t`` added at high risk (logistic)."""
    risk_beta: float = 0.2
    """Step size beta of the running risk estimate (drives the exploration, eq. 11)."""
    cost_weight: float = 1.0
    """Safety reward per unit of per-step cost (R_safe, shaping.py)."""
    eta: EtaSchedule = field(default_factory=EtaSchedule)
    """Efficiency weight eta(r) of eq. 2 (logistic in the posterior risk)."""
    huber_delta: float = 1.0
    """Huber loss threshold on the TD error."""
    max_grad_norm: float = 10.0
    """Global gradient-norm clip."""
    convergence_window: int = 50
    """Updates over which the convergence check looks at the mean max-Q."""
    convergence_tol: float = 0.02
    """Relative spread of the mean max-Q below which DRARL reports convergence."""

    def __post_init__(self) -> None:
        super().__post_init__()
        ints = {"buffer_size": self.buffer_size, "batch_size": self.batch_size,
                "train_every": self.train_every, "gradient_steps": self.gradient_steps,
                "eps_decay_steps": self.eps_decay_steps,
                "convergence_window": self.convergence_window}
        bad = {k: v for k, v in ints.items() if v < 1}
        if bad or self.learning_starts < 0:
            raise ValueError(f"DRARL sizes must be >= 1 (learning_starts >= 0), got {bad or ints}"
                             f", learning_starts={self.learning_starts}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {self.tau}")
        if self.explore_schedule not in ("logistic", "risk-decreasing"):
            raise ValueError(f"explore_schedule must be 'logistic' or 'risk-decreasing', got "
                             f"{self.explore_schedule!r}")
        if not 0.0 <= self.eps_risk_gain <= 1.0:
            raise ValueError(f"eps_risk_gain must be in [0, 1], got {self.eps_risk_gain}")
        if not 0.0 <= self.eps_floor <= min(self.eps_start, self.eps_end) <= 1.0:
            raise ValueError(f"need 0 <= eps_floor <= eps_start, eps_end <= 1, got "
                             f"{self.eps_floor}, {self.eps_start}, {self.eps_end}")


class QNetwork(nn.Module):
    def __init__(self, in_dim: int, n_actions: int, hidden: tuple[int, ...],
                 gen: torch.Generator) -> None:
        super().__init__()
        self.mlp = MLP(in_dim, hidden, n_actions, gen)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        feats = self.mlp.features(x)
        assert self.mlp.head is not None
        return self.mlp.head(feats), feats

    def q_values(self, x: torch.Tensor) -> torch.Tensor:
        """``forward(x)[0]`` as the layers' functions (the per-step greedy action)."""
        head = self.mlp.head
        assert head is not None
        return F.linear(self.mlp.features_functional(x), head.weight, head.bias)


class DRARL(Algorithm):
    action_type: ClassVar[str] = "discrete"
    config: DRARLConfig

    def __init__(self, config: DRARLConfig, env_spec: EnvSpec, *, seed: int) -> None:
        super().__init__(config, env_spec, seed=seed)
        if env_spec.action_type != "discrete" or env_spec.n_actions < 1:
            raise ValueError(f"DRARL needs a discrete action space, got {env_spec.action_type!r}"
                             f" with n_actions={env_spec.n_actions}")
        torch.set_num_threads(config.torch_threads)
        self.gen = torch.Generator().manual_seed(seed)
        es, h = env_spec, config.hidden_sizes
        self.q = QNetwork(es.obs_dim + 1, es.n_actions, h, self.gen)
        self.q_target = QNetwork(es.obs_dim + 1, es.n_actions, h, self.gen)
        self.q_target.load_state_dict(self.q.state_dict())
        self.context_head = ContextHead(self.q.mlp.feature_dim, es.n_contexts, self.gen)
        self.opt = Adam(self.q.parameters(), lr=config.lr)
        self.context = ContextTrainer(
            self.context_head, self.context_features, lr=config.context_lr,
            epochs=config.context_epochs, minibatch_rows=config.context_minibatch_rows,
            every_steps=config.context_every_steps, coef=config.context_coef, gen=self.gen)
        self.obs_norm = ObsNormaliser(es.obs_dim, config.obs_clip)
        self.buffer = ReplayBuffer(config.buffer_size, es.obs_dim)
        self.running_risk = RunningRisk(config.risk_beta)
        self.env_steps = 0
        self.pending = 0  # env steps recorded since the last update
        self.updates = 0
        self.q_means: deque[float] = deque(maxlen=config.convergence_window)
        self.converged_at = -1

    # ------------------------------------------------------------------ acting
    @property
    def collect_steps(self) -> int:
        return self.config.train_every

    def augmented(self, obs: np.ndarray, risk: np.ndarray) -> torch.Tensor:
        """Seed eq. 1: ``S = (s, r)``."""
        s = self.obs_norm(obs)
        r = np.asarray(risk, np.float32)[:, None]
        return torch.from_numpy(np.concatenate([s, r], 1))

    def epsilon(self, running_risk: np.ndarray) -> np.ndarray:
        """Seed eq. 11 (module docstring)."""
        c = self.config
        frac = min(self.env_steps / c.eps_decay_steps, 1.0)
        eps_t = c.eps_start + frac * (c.eps_end - c.eps_start)
        r = np.clip(np.asarray(running_risk, dtype=np.float64), 0.0, 1.0)
        if c.explore_schedule == "risk-decreasing":
            return c.eps_floor + (eps_t - c.eps_floor) * (1.0 - r)
        z = (r - c.eta.risk_mid) / c.eta.risk_width
        return eps_t + (1.0 - eps_t) * c.eps_risk_gain * 0.5 * (1.0 + np.tanh(z / 2.0))

    @torch.no_grad()
    def act(self, batch: AgentBatch, deterministic: bool = False) -> ActOutput:
        q = self.q.q_values(self.augmented(batch.obs, batch.risk))
        greedy = q.argmax(-1).numpy().astype(np.int64)
        if deterministic:
            return ActOutput(greedy)
        # the running estimate advances once per acting step; record() stores the value
        # that comes back in the extras (a worker's copy acts, the main process records)
        run_risk = self.running_risk.step(batch.keys, batch.risk)
        eps = self.epsilon(run_risk)
        explore = torch.rand(len(greedy), generator=self.gen, dtype=torch.float64).numpy() < eps
        rand = torch.randint(self.env_spec.n_actions, (len(greedy),), generator=self.gen)
        actions = np.where(explore, rand.numpy().astype(np.int64), greedy)
        return ActOutput(actions, {"explored": explore, "run_risk": run_risk})

    def context_features(self, obs: np.ndarray, risk: np.ndarray,
                         extra: np.ndarray | None) -> torch.Tensor:
        """The representation the context head reads: the Q-network's trunk features."""
        return self.q(self.augmented(obs, risk))[1]

    @torch.no_grad()
    def predict_context(self, batch: AgentBatch) -> np.ndarray:
        feats = self.context_features(batch.obs, batch.risk, None)
        return self.context_head.predict(feats).numpy().astype(np.int64)

    def record(self, tr: Transition) -> None:
        c, b = self.config, tr.batch
        self.context.record(b.obs, b.risk, tr.context)
        done = tr.terminated | tr.truncated
        if "run_risk" in tr.extras:  # absent after a deterministic act: nothing advanced
            self.running_risk.set(b.keys, tr.extras["run_risk"], done)
        # ---- seed eq. 2: eta(r) R_eff + (1 - eta(r)) R_safe ----
        r_eff, r_safe = split_reward(tr.rewards, tr.reward_terms, tr.costs,
                                     cost_weight=c.cost_weight,
                                     weights=env_weights(self.env_spec.reward_weights))
        reward = risk_weighted_reward(r_eff, r_safe, c.eta(b.risk))
        self.buffer.add(obs=b.obs, risk=b.risk, action=np.asarray(tr.actions).reshape(-1),
                        reward=reward, next_obs=tr.next_obs, next_risk=tr.next_risk,
                        terminated=tr.terminated, context=tr.context)
        self.obs_norm.update(b.obs)
        self.env_steps = tr.env_steps
        self.pending += 1

    def ready_to_update(self) -> bool:
        return (self.pending >= self.config.train_every
                and self.env_steps >= self.config.learning_starts
                and len(self.buffer) >= self.config.batch_size)

    # ------------------------------------------------------------------ update
    def update(self) -> dict[str, float]:
        c = self.config
        stats: dict[str, float] = {}
        for _ in range(c.gradient_steps):
            d = self.buffer.sample(c.batch_size, self.gen)
            s = self.augmented(d["obs"], d["risk"])
            s2 = self.augmented(d["next_obs"], d["next_risk"])
            with torch.no_grad():
                # ---- seed target: y = R + gamma (1 - d)(1 - r') max_a' Q_target(S', a') ----
                y = soft_termination_target(
                    torch.from_numpy(d["reward"]), torch.from_numpy(d["terminated"]),
                    torch.from_numpy(d["next_risk"]), self.q_target(s2)[0].max(-1).values,
                    c.gamma)
            q_all, _ = self.q(s)
            q_sa = q_all.gather(1, torch.from_numpy(d["action"]).long()[:, None]).squeeze(1)
            loss = td = F.huber_loss(q_sa, y, delta=c.huber_delta)
            self.opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(self.opt.param_groups[0]["params"], c.max_grad_norm)
            self.opt.step()
            soft_update(self.q_target, self.q, c.tau)
            stats = {"td_loss": td.item(), **self.context.loss_stats(),
                     "q_mean": float(q_all.detach().max(-1).values.mean())}
        self.pending -= c.train_every
        self.updates += 1
        # ---- convergence check on the mean max-Q ----
        self.q_means.append(stats["q_mean"])
        converged = is_converged(np.asarray(self.q_means), c.convergence_window,
                                 c.convergence_tol)
        if converged and self.converged_at < 0:
            self.converged_at = self.env_steps
        eps0 = float(self.epsilon(np.zeros(1))[0])
        return {**stats, "epsilon": eps0, "converged": float(converged),
                "converged_at_env_steps": float(self.converged_at),
                "buffer_rows": float(len(self.buffer))}

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, Any]:
        return {"q": self.q.state_dict(), "q_target": self.q_target.state_dict(),
                "context_head": self.context_head.state_dict(), "opt": self.opt.state_dict(),
                "obs_norm": self.obs_norm.state_dict(), "buffer": self.buffer.state_dict(),
                "running_risk": self.running_risk.state_dict(), "gen": self.gen.get_state(),
                "counters": torch.tensor([self.env_steps, self.pending, self.updates,
                                          self.converged_at], dtype=torch.int64),
                "q_means": torch.tensor(list(self.q_means), dtype=torch.float64),
                "context": self.context.state_dict()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.q.load_state_dict(state["q"])
        self.q_target.load_state_dict(state["q_target"])
        self.context_head.load_state_dict(state["context_head"])
        self.opt.load_state_dict(state["opt"])
        self.obs_norm.load_state_dict(state["obs_norm"])
        self.buffer.load_state_dict(state["buffer"])
        self.running_risk.load_state_dict(state["running_risk"])
        self.gen.set_state(state["gen"])
        self.env_steps, self.pending, self.updates, self.converged_at = (
            int(v) for v in state["counters"].tolist())
        self.q_means = deque(state["q_means"].tolist(), maxlen=self.config.convergence_window)
        self.context.load_state_dict(state["context"])

    def policy_state(self) -> dict[str, Any]:
        # workers act epsilon-greedily, which needs the running risk and the step count too
        return {"q": self.q.state_dict(), "obs_norm": self.obs_norm.state_dict(),
                "running_risk": self.running_risk.state_dict(),
                "env_steps": self.env_steps}

    def load_policy_state(self, state: dict[str, Any]) -> None:
        self.q.load_state_dict(state["q"])
        self.obs_norm.load_state_dict(state["obs_norm"])
        self.running_risk.load_state_dict(state["running_risk"])
        self.env_steps = int(state["env_steps"])


def soft_termination_target(reward: torch.Tensor, terminated: torch.Tensor,
                            next_risk: torch.Tensor, q_next_max: torch.Tensor,
                            gamma: float) -> torch.Tensor:
    """The seed's target ``y = R + gamma (1 - d)(1 - r') max_a' Q_target(S', a')``: the next
    state's risk ``r'`` (clipped to [0, 1]) is the probability that the episode ends there,
    so the continuation value is weighted by the survival probability ``1 - r'``."""
    survive = (1.0 - terminated.float()) * (1.0 - next_risk.float().clamp(0.0, 1.0))
    return reward.float() + gamma * survive * q_next_max.float()


@torch.no_grad()
def soft_update(target: nn.Module, online: nn.Module, tau: float) -> None:
    """``theta' <- tau theta + (1 - tau) theta'`` (torch's list operations: on the CPU the
    same per-tensor ``mul_`` and ``add_`` as a loop over the parameters, in C++)."""
    targets: list[torch.Tensor] = list(target.parameters())
    onlines: list[torch.Tensor] = list(online.parameters())
    if len(targets) != len(onlines):
        raise ValueError(f"soft_update: {len(targets)} target and {len(onlines)} online "
                         "parameters")
    torch._foreach_mul_(targets, 1.0 - tau)
    torch._foreach_add_(targets, onlines, alpha=tau)


def is_converged(q_means: np.ndarray, window: int, tol: float) -> bool:
    """A full window whose spread is below ``tol (1 + |mean|)``."""
    return bool(len(q_means) >= window
                and np.ptp(q_means[-window:]) <= tol * (1.0 + abs(q_means[-window:].mean())))


TOY_OVERRIDES = {"learning_starts": 100, "train_every": 1, "gradient_steps": 1,
                 "batch_size": 512, "lr": 2e-3, "tau": 0.05, "eps_decay_steps": 800,
                 "gamma": 0.5, "eta": {"risk_mid": 0.5, "risk_width": 0.1}}
"""Config overrides of the learnability test on the toy task (its 1500-step budget; the
toy's future does not depend on the action, and a short horizon lowers the target noise
that otherwise hides its 0.05 lane-change penalty, scaled by eta in danger). ``lr`` 2e-3
since the context head no longer adds its gradient to the trunk (1e-3 left seed 0 at 11.66
of 12.33 with either exploration schedule; 2e-3 reaches 12.33 at seeds 0-2)."""

ALGORITHM = DRARL
CONFIG = DRARLConfig

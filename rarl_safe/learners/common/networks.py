"""Networks shared by the learners: orthogonal init, MLP trunks, actors with JOINT
log-probabilities (the sum over action dimensions: the probability of the whole action, as
PPO's ratio and the Lagrangian surrogate need), critics and the auxiliary context head.

Initialisation draws from a passed ``torch.Generator`` (never the global one).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def init_layer(layer: nn.Linear, gain: float, generator: torch.Generator) -> nn.Linear:
    """Orthogonal weights with ``gain``, zero bias (the PPO implementation details)."""
    nn.init.orthogonal_(layer.weight, gain=gain, generator=generator)
    nn.init.zeros_(layer.bias)
    return layer


class MLP(nn.Module):
    """tanh MLP ``in_dim -> hidden... -> out_dim`` (``out_dim=0``: the trunk only)."""

    def __init__(self, in_dim: int, hidden: tuple[int, ...], out_dim: int,
                 generator: torch.Generator, out_gain: float = 1.0) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        prev = in_dim
        for h in hidden:
            layers += [init_layer(nn.Linear(prev, h), math.sqrt(2.0), generator), nn.Tanh()]
            prev = h
        self.trunk = nn.Sequential(*layers)
        self.feature_dim = prev
        self.head = init_layer(nn.Linear(prev, out_dim), out_gain, generator) if out_dim else None

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.trunk(x)

    def features_functional(self, x: torch.Tensor) -> torch.Tensor:
        """:meth:`features` as the layers' own functions (``F.linear``, ``torch.tanh``): the
        same values without ``nn.Module``'s call overhead, for the forward of every step."""
        for layer in self.trunk:
            x = (F.linear(x, layer.weight, layer.bias) if isinstance(layer, nn.Linear)
                 else torch.tanh(x))
        return x

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        assert self.head is not None
        return self.head(self.trunk(x))


class GaussianActor(nn.Module):
    """Diagonal Gaussian policy; state-independent log standard deviation."""

    def __init__(self, in_dim: int, act_dim: int, hidden: tuple[int, ...],
                 generator: torch.Generator, log_std_init: float = 0.0) -> None:
        super().__init__()
        self.net = MLP(in_dim, hidden, act_dim, generator, out_gain=0.01)
        self.log_std = nn.Parameter(torch.full((act_dim,), float(log_std_init)))
        self.feature_dim = self.net.feature_dim

    def dist_from_features(self, feats: torch.Tensor) -> torch.distributions.Normal:
        assert self.net.head is not None
        mean = self.net.head(feats)
        # argument validation costs more than the tiny network's forward pass
        return torch.distributions.Normal(mean, self.log_std.exp().expand_as(mean),
                                          validate_args=False)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.net.features(x)

    @staticmethod
    def log_prob(dist: torch.distributions.Normal, actions: torch.Tensor) -> torch.Tensor:
        """Joint log-probability (sum over dimensions), shape (B,)."""
        return dist.log_prob(actions).sum(-1)

    @staticmethod
    def entropy(dist: torch.distributions.Normal) -> torch.Tensor:
        return dist.entropy().sum(-1)

    @staticmethod
    def sample(dist: torch.distributions.Normal, generator: torch.Generator) -> torch.Tensor:
        noise = torch.randn(dist.mean.shape, generator=generator, dtype=dist.mean.dtype)
        return dist.mean + dist.stddev * noise

    def act_from_features(self, feats: torch.Tensor, generator: torch.Generator,
                          deterministic: bool) -> torch.Tensor:
        """What ``act`` draws (the mean, or :meth:`sample` of the distribution) computed
        without building one: the same tensor operations, so the same values bit for bit;
        ``torch.distributions`` costs more than this network's forward pass per step."""
        head = self.net.head
        assert head is not None
        mean = F.linear(feats, head.weight, head.bias)
        if deterministic:
            return mean
        noise = torch.randn(mean.shape, generator=generator, dtype=mean.dtype)
        return mean + self.log_std.exp().expand_as(mean) * noise


class CategoricalActor(nn.Module):
    """Categorical policy over ``n_actions`` (a discrete action is one joint choice)."""

    def __init__(self, in_dim: int, n_actions: int, hidden: tuple[int, ...],
                 generator: torch.Generator) -> None:
        super().__init__()
        self.net = MLP(in_dim, hidden, n_actions, generator, out_gain=0.01)
        self.feature_dim = self.net.feature_dim

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.net.features(x)

    def dist_from_features(self, feats: torch.Tensor) -> torch.distributions.Categorical:
        assert self.net.head is not None
        return torch.distributions.Categorical(logits=self.net.head(feats), validate_args=False)

    @staticmethod
    def log_prob(dist: torch.distributions.Categorical, actions: torch.Tensor) -> torch.Tensor:
        return dist.log_prob(actions.reshape(-1).long())

    @staticmethod
    def entropy(dist: torch.distributions.Categorical) -> torch.Tensor:
        return dist.entropy()

    @staticmethod
    def sample(dist: torch.distributions.Categorical,
               generator: torch.Generator) -> torch.Tensor:
        return torch.multinomial(dist.probs, 1, generator=generator).reshape(-1)

    def act_from_features(self, feats: torch.Tensor, generator: torch.Generator,
                          deterministic: bool) -> torch.Tensor:
        """What ``act`` draws (the most probable action, or :meth:`sample`) without building
        the distribution: its probabilities computed as ``Categorical`` does (logits
        normalised by their log-sum-exp, then softmax), so the same values bit for bit."""
        head = self.net.head
        assert head is not None
        logits = F.linear(feats, head.weight, head.bias)
        probs = F.softmax(logits - logits.logsumexp(dim=-1, keepdim=True), dim=-1)
        if deterministic:
            return probs.argmax(-1)
        return torch.multinomial(probs, 1, generator=generator).reshape(-1)


class Critic(nn.Module):
    """State (or state-action) value ``in_dim -> 1``."""

    def __init__(self, in_dim: int, hidden: tuple[int, ...], generator: torch.Generator) -> None:
        super().__init__()
        self.net = MLP(in_dim, hidden, 1, generator, out_gain=1.0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)


class ContextHead(nn.Module):
    """The auxiliary scenario-recognition head every method carries (contract C2): a linear
    classifier of the ground-truth context label on the method's own representation."""

    def __init__(self, feature_dim: int, n_contexts: int, generator: torch.Generator) -> None:
        super().__init__()
        self.linear = init_layer(nn.Linear(feature_dim, n_contexts), 0.01, generator)
        self.n_contexts = n_contexts

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        return self.linear(feats)

    def loss(self, feats: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
        """Cross-entropy over the rows with a label (label -1 skipped; 0 if none)."""
        keep = (labels >= 0) & (labels < self.n_contexts)
        if not bool(keep.any()):
            return feats.sum() * 0.0
        return F.cross_entropy(self.linear(feats[keep]), labels[keep].long())

    def predict(self, feats: torch.Tensor) -> torch.Tensor:
        return self.linear(feats).argmax(-1)


def make_actor(in_dim: int, action_type: str, act_dim: int, n_actions: int,
               hidden: tuple[int, ...], generator: torch.Generator,
               log_std_init: float = 0.0) -> GaussianActor | CategoricalActor:
    if action_type == "continuous":
        return GaussianActor(in_dim, act_dim, hidden, generator, log_std_init)
    if action_type == "discrete":
        return CategoricalActor(in_dim, n_actions, hidden, generator)
    raise ValueError(f"action_type must be 'continuous' or 'discrete', got {action_type!r}")

"""Wrappers that put the risk posterior and the shield around other people's environments
(docs/wrappers.md): PettingZoo (:class:`ShieldedParallelEnv`), highway-env (lazily,
``rarl_safe.wrappers.highway_env``) and the plain function :func:`shield_action`.

Importing this package imports PettingZoo and the scenarios package, not libsumo (started
when an env resets) nor highway-env (``rarl_safe.wrappers.highway_env``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rarl_safe.shield import ShieldConfig
    from rarl_safe.wrappers.function import shield_action
    from rarl_safe.wrappers.pettingzoo import ShieldedParallelEnv


def make_env(scenario: str, *, demand: str, seed: int | None, shield: bool,
             shield_config: ShieldConfig | None = None, risk: bool = True,
             intervention_cost: float = 0.0, **env_kwargs: Any) -> ShieldedParallelEnv:
    """``scenarios.make(scenario, demand=..., seed=..., **env_kwargs)`` wrapped in a
    :class:`ShieldedParallelEnv` (shield on or off, risk column, intervention cost)."""
    from rarl_safe.wrappers.pettingzoo import ShieldedParallelEnv
    from scenarios import make

    env = make(scenario, demand=demand, seed=seed, **env_kwargs)
    return ShieldedParallelEnv(env, shield=shield, shield_config=shield_config, risk=risk,
                               intervention_cost=intervention_cost, seed=seed)


def __getattr__(name: str) -> Any:
    if name == "shield_action":
        from rarl_safe.wrappers.function import shield_action

        return shield_action
    if name == "ShieldedParallelEnv":
        from rarl_safe.wrappers.pettingzoo import ShieldedParallelEnv

        return ShieldedParallelEnv
    raise AttributeError(f"module 'rarl_safe.wrappers' has no attribute {name!r}")


__all__ = ["ShieldedParallelEnv", "make_env", "shield_action"]

"""Formal verification of the shield (``rarl-safe verify``, docs/verify.md).

z3 proves the shield's lemmas (fallback feasibility, forward invariance, conservativeness of
the linear rows, no collision; lane changes and conflict zones) over the whole state box of a
configuration, or returns a counterexample. Heavy modules load on first use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from rarl_safe.verify.cache import VerificationError, cached_verdict, require_verified
    from rarl_safe.verify.run import VerifyReport, verify_config
    from rarl_safe.verify.unchecked import unchecked_config, unchecked_risk_schedule

_WHERE = {
    "VerificationError": "cache",
    "cached_verdict": "cache",
    "require_verified": "cache",
    "VerifyReport": "run",
    "verify_config": "run",
    "unchecked_config": "unchecked",
    "unchecked_risk_schedule": "unchecked",
}

__all__ = [
    "VerificationError",
    "VerifyReport",
    "cached_verdict",
    "require_verified",
    "unchecked_config",
    "unchecked_risk_schedule",
    "verify_config",
]


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'rarl_safe.verify' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"rarl_safe.verify.{_WHERE[name]}"), name)

"""``Adam`` without the ``torch._dynamo`` import: the same update, a faster process start.

``torch.optim.Optimizer`` wraps ``add_param_group`` (called by the constructor),
``zero_grad``, ``state_dict``, ``load_state_dict`` and every ``step`` in
``torch._disable_dynamo`` / a ``torch._dynamo.graph_break`` guard, which import
``torch._dynamo`` the first time they run: about 3 s of imports (sympy, torch.fx, ...) per
process on the 2-core machine, paid by every training run and worker before its first
update, for guards that matter only under ``torch.compile``, which the learners never use.

:class:`Adam` calls the undecorated methods (``inspect.unwrap``: the decorators use
``functools.wraps``) with gradients off as ``Adam.step``'s guard would set them; the update
itself is torch's own ``torch.optim.adam.adam``, so parameters and optimiser state are the
same bit for bit (tests/learners/test_optim.py).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

import torch

_Optimizer = torch.optim.Optimizer


def _undecorated(fn: Any) -> Any:
    """The function inside torch's guards (dynamo, and the step profiling hook torch puts
    on a class's ``step`` once an instance exists)."""
    return inspect.unwrap(fn)


_ADD_PARAM_GROUP = _undecorated(_Optimizer.add_param_group)
_ZERO_GRAD = _undecorated(_Optimizer.zero_grad)
_STATE_DICT = _undecorated(_Optimizer.state_dict)
_LOAD_STATE_DICT = _undecorated(_Optimizer.load_state_dict)
_ADAM_STEP = _undecorated(torch.optim.Adam.step)


class Adam(torch.optim.Adam):
    """:class:`torch.optim.Adam` that never imports ``torch._dynamo`` (module docstring).

    ``foreach`` defaults to True (torch picks the per-parameter Python loop on the CPU): the
    list implementation runs the same arithmetic per tensor (lerp, mul + addcmul, sqrt, div,
    add, addcdiv) in C++ loops, so the values are the same bit for bit at a fraction of the
    Python overhead of a small network's step."""

    def __init__(self, params: Any, lr: float = 1e-3, **kwargs: Any) -> None:
        kwargs.setdefault("foreach", True)
        super().__init__(params, lr=lr, **kwargs)

    def add_param_group(self, param_group: dict[str, Any]) -> None:
        _ADD_PARAM_GROUP(self, param_group)

    def zero_grad(self, set_to_none: bool = True) -> None:
        _ZERO_GRAD(self, set_to_none)

    def state_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = _STATE_DICT(self)
        return out

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        _LOAD_STATE_DICT(self, state_dict)

    def step(self, closure: Callable[[], float] | None = None) -> Any:
        with torch.set_grad_enabled(bool(self.defaults["differentiable"])):
            return _ADAM_STEP(self, closure)

"""Training stops at the first non-finite number, naming the tensor and the step.

A NaN that reaches a network spreads through every later update: the run would go on, write
NaN results and checkpoints, and every resume would start from them. So the trainer checks

* every input a learner records (:func:`check_transition`: observations, states, risks,
  actions, rewards, costs; ``barrier_m`` may be NaN, "unknown", by contract),
* every gradient, as it is computed (:func:`guard_gradients`: a hook on each parameter),
* every loss the update reports (:func:`check_update_scalars`: keys with "loss" in the name),
* every weight and optimiser state after each update (:func:`check_weights`), and every
  tensor of a checkpoint's learner state before it is restored (:func:`check_state_tree`),

and raises :class:`NonFiniteError`, whose message names the tensor (``critic.net.0.weight``,
``input next_obs``) and where (update number, environment step).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np
import torch

_INPUT_FIELDS = ("actions", "proposed", "rewards", "reward_terms", "costs", "next_obs",
                 "next_state", "next_risk")
_BATCH_FIELDS = ("obs", "state", "risk")


class NonFiniteError(FloatingPointError):
    """A non-finite loss, gradient, weight or input; the message names it and the step."""


def _describe(values: np.ndarray) -> str:
    bad = ~np.isfinite(values)
    first = tuple(int(i) for i in np.argwhere(bad)[0]) if values.ndim else ()
    return (f"{int(bad.sum())} non-finite value(s) of {values.size}, first "
            f"{float(values[first] if first else values.item())!r} at index {list(first)}")


def modules_of(obj: Any) -> dict[str, torch.nn.Module]:
    """The torch modules among ``obj``'s attributes (one level into dicts/lists), by name."""
    found: dict[str, torch.nn.Module] = {}
    seen: set[int] = set()

    def add(name: str, value: Any) -> None:
        if isinstance(value, torch.nn.Module) and id(value) not in seen:
            seen.add(id(value))
            found[name] = value

    for name, value in vars(obj).items():
        add(name, value)
        if isinstance(value, Mapping):
            for k, v in value.items():
                add(f"{name}.{k}", v)
        elif isinstance(value, list | tuple):
            for i, v in enumerate(value):
                add(f"{name}.{i}", v)
    return found


def optimisers_of(obj: Any) -> dict[str, torch.optim.Optimizer]:
    """The torch optimisers among ``obj``'s attributes, by name."""
    return {k: v for k, v in vars(obj).items() if isinstance(v, torch.optim.Optimizer)}


def named_tensors(obj: Any) -> Iterator[tuple[str, torch.Tensor]]:
    """Every floating parameter and buffer of ``obj``'s modules and every floating optimiser
    state tensor, with a dotted name."""
    for mod_name, module in modules_of(obj).items():
        for name, p in module.named_parameters():
            yield f"{mod_name}.{name}", p.detach()
        for name, b in module.named_buffers():
            if b.is_floating_point():
                yield f"{mod_name}.{name}", b
    for opt_name, opt in optimisers_of(obj).items():
        for group_no, group in enumerate(opt.param_groups):
            lr = group.get("lr")
            if isinstance(lr, float) and not np.isfinite(lr):
                yield f"{opt_name}.param_groups[{group_no}].lr", torch.tensor(lr)
        for k, state in enumerate(opt.state.values()):
            for key, value in state.items():
                if isinstance(value, torch.Tensor) and value.is_floating_point():
                    yield f"{opt_name}.state[{k}].{key}", value


def check_weights(obj: Any, where: str) -> None:
    """Raise :class:`NonFiniteError` naming the first non-finite weight or optimiser state."""
    for name, tensor in named_tensors(obj):
        if not bool(torch.isfinite(tensor).all()):
            raise NonFiniteError(f"non-finite weight {name} {where}: "
                                 f"{_describe(tensor.cpu().numpy())}")


class WeightGuard:
    """:func:`check_weights` for the checks after every update of one learner: all its
    floating parameters, buffers and optimiser states tested by one ``isfinite`` over their
    concatenation (the module tensors listed once per set of modules, the optimiser states,
    which optimisers create and a restore replaces, every time), and only when that finds a
    non-finite value the named check, for the message."""

    def __init__(self, obj: Any) -> None:
        self.obj = obj
        self._modules: tuple[int, ...] = ()
        self._module_tensors: list[torch.Tensor] = []

    def _tensors(self) -> list[torch.Tensor]:
        mods = modules_of(self.obj)
        ids = tuple(id(m) for m in mods.values())
        if ids != self._modules:
            self._modules = ids
            self._module_tensors = [
                t for m in mods.values()
                for t in [*(p.detach() for p in m.parameters()),
                          *(b for b in m.buffers() if b.is_floating_point())]]
        out = list(self._module_tensors)
        for opt in optimisers_of(self.obj).values():
            for state in opt.state.values():
                out += [v for v in state.values()
                        if isinstance(v, torch.Tensor) and v.is_floating_point()]
        return out

    def check(self, where: str) -> None:
        tensors = self._tensors()
        flat = torch.cat([t.reshape(-1) for t in tensors]) if tensors else torch.zeros(0)
        lrs = [g.get("lr") for o in optimisers_of(self.obj).values() for g in o.param_groups]
        if not bool(torch.isfinite(flat).all()) or not all(
                np.isfinite(lr) for lr in lrs if isinstance(lr, float)):
            check_weights(self.obj, where)


def check_state_tree(state: Any, where: str, path: str = "") -> None:
    """Every floating tensor or array of a nested state (a checkpoint's learner state: weights,
    normalisers, stored rollouts) finite; :class:`NonFiniteError` naming its key path."""
    if isinstance(state, Mapping):
        for k, v in state.items():
            check_state_tree(v, where, f"{path}.{k}" if path else str(k))
    elif isinstance(state, list | tuple):
        for i, v in enumerate(state):
            check_state_tree(v, where, f"{path}[{i}]")
    elif isinstance(state, torch.Tensor | np.ndarray):
        arr = state.detach().cpu().numpy() if isinstance(state, torch.Tensor) else state
        if arr.dtype.kind == "f" and not np.isfinite(arr).all():
            raise NonFiniteError(f"non-finite tensor {path} {where}: {_describe(arr)}")


def guard_gradients(obj: Any, where: Callable[[], str]) -> list[Any]:
    """Hook every parameter of ``obj``'s modules: a non-finite gradient raises
    :class:`NonFiniteError` (out of ``backward``) naming the parameter and ``where()``.
    Returns the hook handles."""
    handles = []
    for mod_name, module in modules_of(obj).items():
        for name, p in module.named_parameters():
            if not p.requires_grad:
                continue

            def hook(grad: torch.Tensor, name: str = f"{mod_name}.{name}") -> None:
                if not bool(torch.isfinite(grad).all()):
                    raise NonFiniteError(f"non-finite gradient of {name} {where()}: "
                                         f"{_describe(grad.detach().cpu().numpy())}")

            handles.append(p.register_hook(hook))
    return handles


def check_update_scalars(stats: Mapping[str, Any], where: str) -> None:
    """A reported loss (a key containing "loss") must be finite."""
    for key, value in stats.items():
        if "loss" in key and isinstance(value, float | int) and not np.isfinite(value):
            raise NonFiniteError(f"non-finite loss {key} = {value!r} {where}")


def check_transition(tr: Any, where: str) -> None:
    """Every numeric input of a :class:`rarl_safe.learners.base.Transition` must be finite."""
    arrays = [(f"batch.{f}", getattr(tr.batch, f)) for f in _BATCH_FIELDS]
    arrays += [(f, getattr(tr, f)) for f in _INPUT_FIELDS]
    for name, value in arrays:
        arr = np.asarray(value)
        if arr.dtype.kind == "f" and not np.isfinite(arr).all():
            raise NonFiniteError(f"non-finite input {name} {where}: {_describe(arr)}")

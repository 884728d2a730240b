"""Controllers that ``rarl-safe shield`` drives the controlled vehicles with (docs/wrappers.md).

Built-in names: ``sumo`` (SUMO's Krauss + LC2013 with aggressive parameters), ``idm`` (IDM +
MOBIL in Python), ``random`` (uniform accelerations, random lane changes), ``careless`` (mostly
full throttle); ``policy:RUN_DIR`` a trained run's policy
(:class:`rarl_safe.learners.policy.PolicyController`); any other value is a user callable
``module:function``
(:data:`rarl_safe.controllers.base.UserController`).

Junctions, unshielded (docs/liveness.md): none of them has SUMO's own right-of-way or
keep-clear. The bridge turns SUMO's checks off for every controlled vehicle (speed mode 32:
our commands are executed exactly), so SUMO brakes a controlled vehicle neither for a foe
with priority nor for a red light. ``idm`` and ``sumo`` obey the bridge's junction model
instead (its virtual obstacles: red lights, conflict yield points, keep-clear stop lines,
occupied crossings, lane ends; :mod:`scenarios.sumo.junctions`), which is derived from the
same foe matrix but decides yields by its own gap tests; the hour-long soak shows where that
locks a network. ``random`` and ``careless`` ignore junctions altogether: they are stress
proposals for the shield, not drivers; run unshielded they block junctions and collide, by
design.
"""

from __future__ import annotations

from rarl_safe.controllers.base import (
    CallableController,
    Controller,
    ControllerError,
    UserController,
    check_proposal,
    load_callable,
)
from rarl_safe.shield import ShieldConfig

BUILTIN: tuple[str, ...] = ("sumo", "idm", "random", "careless")
#: ``policy:RUN_DIR``: the policy of a ``rarl-safe train`` run directory.
POLICY_PREFIX = "policy:"


def make_controller(name: str, config: ShieldConfig) -> Controller:
    """The controller called ``name`` (built-in or ``module:function``); ``config`` gives the
    actuation interval the random ones draw from."""
    from rarl_safe.controllers.python_models import (
        CarelessController,
        IdmMobilController,
        RandomController,
    )
    from rarl_safe.controllers.sumo_model import SumoModelController

    if name == "sumo":
        return SumoModelController()
    if name == "idm":
        return IdmMobilController()
    if name == "random":
        return RandomController(config)
    if name == "careless":
        return CarelessController(config)
    if name.startswith(POLICY_PREFIX):
        from rarl_safe.learners.policy import PolicyController

        try:
            return PolicyController(name[len(POLICY_PREFIX):])
        except FileNotFoundError as err:
            raise ControllerError(f"controller {name!r}: {err}") from err
    if ":" not in name:
        raise ControllerError(f"unknown controller {name!r}: choose one of "
                              f"{', '.join(BUILTIN)}, or give a Python callable as "
                              "module:function")
    return CallableController(name, load_callable(name))


__all__ = ["BUILTIN", "CallableController", "Controller", "ControllerError", "UserController",
           "check_proposal", "load_callable", "make_controller"]

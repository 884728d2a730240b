"""The shield in SUMO: the one place in ``rarl_safe`` that knows both the shield and the bridge.

``scenarios`` never imports ``rarl_safe``; everything that turns the bridge's per-step scene
into the shield's inputs, runs the shield inside a SUMO world, or judges what happened there
lives here:

* :mod:`.adapter`: the bridge's :class:`scenarios.sumo.scene.Scene` as the shield's
  :class:`~rarl_safe.shield.Scene` (longitudinal, lateral, comfort and conflict relations);
* :mod:`.safety_filter`: :class:`SumoSafetyFilter`, the risk posterior and ``Shield.filter``
  on one bridge scene (the step every wrapper and runner shares);
* :mod:`.closed_loop`: careless controlled vehicles in SUMO behind the shield, and the
  :class:`FaultJudge` that classifies every collision;
* :mod:`.platoon`: the closed-form platoon world (same kinematics as the shield) used by
  ``rarl-safe shield-demo`` and the closed-loop tests;
* :mod:`.run`: the runner behind ``rarl-safe shield`` (any controller, shielded or not).

Importing this package imports nothing heavy; the submodules import libsumo only when a
world starts.
"""

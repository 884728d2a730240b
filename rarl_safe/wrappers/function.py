"""The plain function API for any simulator: a :class:`~rarl_safe.shield.Scene` in, the safe
action out (docs/tutorial_shield.md, "Any simulator").

``shield_action`` is :meth:`rarl_safe.shield.Shield.filter` behind one call: it keeps one
:class:`~rarl_safe.shield.Shield` per configuration (the QP workspace is built once and
reused), broadcasts a scalar risk, and returns the whole
:class:`~rarl_safe.shield.ShieldResult` (``accel_mps2``, ``lane_change``, ``intervened``,
``fallback``, ``explain()``). A loop that wants its own solver settings or the predictive mode
builds a ``Shield`` itself; the result is the same.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from rarl_safe.shield import Scene, Shield, ShieldConfig, ShieldResult

_SHIELDS: dict[ShieldConfig, Shield] = {}
_MAX_CACHED = 8


def shield_for(config: ShieldConfig | None = None) -> Shield:
    """The cached :class:`Shield` of ``config`` (default :class:`ShieldConfig`)."""
    cfg = config if config is not None else ShieldConfig()
    got = _SHIELDS.get(cfg)
    if got is None:
        if len(_SHIELDS) >= _MAX_CACHED:
            _SHIELDS.pop(next(iter(_SHIELDS)))
        got = _SHIELDS[cfg] = Shield(cfg)
    return got


def shield_action(scene: Scene, accel_mps2: ArrayLike, *, risk: ArrayLike = 0.0,
                  lane_change: ArrayLike | None = None,
                  config: ShieldConfig | None = None) -> ShieldResult:
    """Safe accelerations (and admitted lane changes) for the controlled vehicles of ``scene``.

    ``accel_mps2`` (N,) proposed accelerations [m/s²]; ``risk`` a scalar or (N,) in [0, 1]
    (0: the least margin, 1: the most); ``lane_change`` (N,) in {-1 right, 0 keep, +1 left}
    or None; ``config`` the vehicles' and the road's limits (default ``ShieldConfig()``:
    0.1 s steps, -6..2.5 m/s²). Uncontrolled entries are ignored.
    """
    n = scene.n_vehicles
    risk_v = np.broadcast_to(np.asarray(risk, dtype=float), (n,))
    return shield_for(config).filter(scene, accel_mps2=accel_mps2, risk=risk_v,
                                     lane_change=lane_change)

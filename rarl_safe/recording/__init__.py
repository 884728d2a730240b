"""Recordings of runs (``--record``) and their top-down animations (``rarl-safe render``).

* :class:`Recorder`: fed one step at a time (vehicle states, risk, what the shield did,
  collisions), gives a :class:`Recording`;
* :meth:`Recording.save` / :func:`load_recording`: a compressed ``.npz`` file, identical byte
  for byte for the same seeded run (:mod:`.recording` lists its arrays);
* :mod:`.render`: the animation (matplotlib, no display needed).

Importing this package imports numpy only.
"""

from rarl_safe.recording.recorder import Recorder, net_reference, resolve_net
from rarl_safe.recording.recording import (
    COLLIDED,
    CONTROLLED,
    FALLBACK,
    INTERVENED,
    LANE_CHANGE_REFUSED,
    Recording,
    load_recording,
)

__all__ = ["COLLIDED", "CONTROLLED", "FALLBACK", "INTERVENED", "LANE_CHANGE_REFUSED",
           "Recorder", "Recording", "load_recording", "net_reference", "resolve_net"]

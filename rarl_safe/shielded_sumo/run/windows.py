"""Per-window metrics of a ``rarl-safe shield`` run (5 simulated minutes by default).

A long run's totals hide a jam that builds up or a deadlock that starts late; each window
(``window_s`` of simulated time, the last one possibly shorter) reports:

* ``outflow_veh_per_h``: vehicles that left the network (SUMO's arrivals: every route ends at
  a sink of the network, so this is the detector of the network's outflow) per hour;
* ``mean_speed_mps``: mean over all vehicle-steps in the network; ``mean_speed_controlled_mps``
  over the controlled ones (null without any);
* ``vehicles_mean`` / ``vehicles_end``: vehicles in the network (mean over the window's steps,
  and at its end), ``controlled_end`` the controlled ones at its end;
* ``collisions_at_fault``: at-fault collisions in the window;
* ``shield_ms`` / ``risk_ms``: p50, p99 and max wall time per step (null without a shield);
* ``rss_mb``: resident memory of the process at the window's end (``/proc/self/statm``; the
  peak from ``getrusage`` where that file does not exist);
* ``deadlock_s``: seconds of the window spent in a deadlock (:mod:`scenarios.sumo.deadlock`).
"""

from __future__ import annotations

import os
import resource
from dataclasses import dataclass, field
from typing import Any

import numpy as np

WINDOW_S = 300.0


def rss_mb() -> float:
    """Resident memory of this process [MB]."""
    try:
        with open("/proc/self/statm", encoding="ascii") as fh:
            pages = int(fh.read().split()[1])
        return pages * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


def latency_stats(ms: list[float]) -> dict[str, float | None]:
    """p50, p99 and max of per-step times [ms] (nulls for none)."""
    arr = np.asarray([m for m in ms if np.isfinite(m)], dtype=float)
    if arr.size == 0:
        return {"p50": None, "p99": None, "max": None}
    return {"p50": float(np.percentile(arr, 50)), "p99": float(np.percentile(arr, 99)),
            "max": float(arr.max())}


@dataclass
class WindowLog:
    """Accumulates one run's windows; call :meth:`step` once per step, :meth:`close` at the
    end."""

    window_s: float = WINDOW_S
    windows: list[dict[str, Any]] = field(default_factory=list)
    _start_s: float = 0.0
    _steps: int = 0
    _arrived: int = 0
    _speed_sum: float = 0.0
    _veh_sum: int = 0
    _ctrl_speed_sum: float = 0.0
    _ctrl_sum: int = 0
    _at_fault: int = 0
    _deadlock0: float = 0.0
    _shield: list[float] = field(default_factory=list)
    _risk: list[float] = field(default_factory=list)
    _last: tuple[float, int, int, float] = (0.0, 0, 0, 0.0)

    def step(self, time_s: float, speed_mps: np.ndarray, controlled: np.ndarray, arrived: int,
             at_fault: int, shield_ms: float, risk_ms: float, deadlock_s: float) -> None:
        """One step ending at ``time_s``; ``speed_mps`` / ``controlled`` of the scene in the
        network then; ``arrived`` vehicles left the network and ``at_fault`` at-fault
        collisions happened during it."""
        n = int(speed_mps.size)
        self._steps += 1
        self._arrived += arrived
        self._speed_sum += float(speed_mps.sum())
        self._veh_sum += n
        cs = speed_mps[controlled]
        self._ctrl_speed_sum += float(cs.sum())
        self._ctrl_sum += int(cs.size)
        self._at_fault += at_fault
        self._shield.append(shield_ms)
        self._risk.append(risk_ms)
        self._last = (time_s, n, int(cs.size), deadlock_s)
        if time_s - self._start_s >= self.window_s - 1e-6:
            self._flush()

    def _flush(self) -> None:
        if self._steps == 0:
            return
        t, n_end, ctrl_end, dl = self._last
        span_h = max(t - self._start_s, 1e-9) / 3600.0
        self.windows.append({
            "start_s": round(self._start_s, 3), "end_s": round(t, 3),
            "outflow_veh_per_h": self._arrived / span_h,
            "mean_speed_mps": self._speed_sum / self._veh_sum if self._veh_sum else None,
            "mean_speed_controlled_mps": (self._ctrl_speed_sum / self._ctrl_sum
                                          if self._ctrl_sum else None),
            "vehicles_mean": self._veh_sum / self._steps, "vehicles_end": n_end,
            "controlled_end": ctrl_end, "collisions_at_fault": self._at_fault,
            "shield_ms": latency_stats(self._shield), "risk_ms": latency_stats(self._risk),
            "rss_mb": rss_mb(), "deadlock_s": round(dl - self._deadlock0, 3),
        })
        self._start_s, self._deadlock0 = t, dl
        self._steps = self._arrived = self._veh_sum = self._ctrl_sum = self._at_fault = 0
        self._speed_sum = self._ctrl_speed_sum = 0.0
        self._shield, self._risk = [], []

    def close(self) -> list[dict[str, Any]]:
        """Flush the last (partial) window; return all windows."""
        self._flush()
        return self.windows

"""One recording drawn top-down on one matplotlib axes, frame by frame (``rarl-safe render``).

The road is drawn once: the SUMO network's lanes (sumolib) as grey bands a little narrower
than the lane so the gaps read as lane markings; a replay's lanelets as filled outlines; a
recording with neither gets every vehicle's path over the clip as a faint trace. Per frame:
vehicles as oriented rectangles filled by risk, controlled ones outlined in black, and
markers in points (visible at any zoom): a blue ring where the shield changed the
acceleration or refused a lane change, a magenta square on the fallback, an orange triangle
on the side of a refused lane change, a red star where a collision happened (kept for
:data:`COLLISION_HOLD_S`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from rarl_safe.recording.recorder import resolve_net
from rarl_safe.recording.recording import (
    COLLIDED,
    CONTROLLED,
    FALLBACK,
    INTERVENED,
    LANE_CHANGE_REFUSED,
    Recording,
)

COLLISION_HOLD_S = 3.0
ROAD, GRASS, TRACE = "#6b6b6b", "#e4ecdc", "#c9c9c9"
MARKERS: dict[str, dict[str, Any]] = {
    "intervened": {"marker": "o", "facecolors": "none", "edgecolors": "#1f5fd6",
                   "linewidths": 1.3},
    "fallback": {"marker": "s", "facecolors": "none", "edgecolors": "#d61fbf",
                 "linewidths": 1.5},
    "refused": {"marker": "^", "c": "#ff8c00", "linewidths": 0},
    "collision": {"marker": "*", "c": "#e00000", "edgecolors": "k", "linewidths": 0.5},
}


def rectangles(centre: NDArray[Any], heading: NDArray[Any], length: NDArray[Any],
               width: NDArray[Any]) -> NDArray[np.float64]:
    """(N, 4, 2) corners of oriented rectangles."""
    c, s = np.cos(heading), np.sin(heading)
    fwd = np.stack([c, s], axis=1) * (0.5 * length)[:, None]
    left = np.stack([-s, c], axis=1) * (0.5 * width)[:, None]
    signs = np.array([(1, 1), (1, -1), (-1, -1), (-1, 1)], dtype=float)
    return (np.asarray(centre, dtype=float)[:, None, :] + signs[None, :, 0:1] * fwd[:, None, :]
            + signs[None, :, 1:2] * left[:, None, :])


def road_bounds(rec: Recording) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """(lower-left, upper-right) of the road (network or stored lanes); None without one."""
    net = resolve_net(rec.meta)
    if net is not None:
        import sumolib

        (x0, y0), (x1, y1) = sumolib.net.readNet(str(net)).getBBoxXY()
        return np.array([x0, y0], dtype=float), np.array([x1, y1], dtype=float)
    if rec.lane_xy_m.size:
        return rec.lane_xy_m.min(axis=0).astype(float), rec.lane_xy_m.max(axis=0).astype(float)
    return None


class Panel:
    """The axes ``ax`` showing ``rec``; ``metres_to_points``: the view's scale (for lane
    widths); ``norm``/``cmap``: the risk colouring shared by every panel."""

    def __init__(self, ax: Any, rec: Recording, title: str, metres_to_points: float,
                 norm: Any, cmap: Any, clip: range) -> None:
        from matplotlib.collections import PolyCollection

        self.ax, self.rec, self.norm, self.cmap = ax, rec, norm, cmap
        ax.set_facecolor(GRASS)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(title, fontsize=9)
        self._draw_road(metres_to_points, clip)
        self.cars: Any = PolyCollection([], zorder=5, antialiased=False)
        ax.add_collection(self.cars)
        self.marks = {k: ax.scatter([], [], zorder=7, **v) for k, v in MARKERS.items()}
        self.clock = ax.text(0.01, 0.98, "", transform=ax.transAxes, va="top", ha="left",
                             fontsize=8, zorder=9, family="monospace",
                             bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 2})
        self._tally = np.cumsum([0] + [int(np.count_nonzero(rec.flags[rec.rows(k)]
                                                            & INTERVENED))
                                       for k in range(rec.frames)])

    def _draw_road(self, m2pt: float, clip: range) -> None:
        from matplotlib.collections import LineCollection, PolyCollection

        rec, ax = self.rec, self.ax
        net = resolve_net(rec.meta)
        if net is not None:
            import sumolib

            lines, widths = [], []
            for edge in sumolib.net.readNet(str(net), withInternal=True).getEdges():
                if edge.getFunction() in ("walkingarea", "crossing"):
                    continue
                for lane in edge.getLanes():
                    if not lane.allows("passenger"):
                        continue
                    lines.append(np.asarray(lane.getShape(), dtype=float))
                    widths.append(max(lane.getWidth() * 0.88 * m2pt, 0.5))
            ax.add_collection(LineCollection(lines, linewidths=widths, colors=ROAD, zorder=1,
                                             capstyle="butt"))
        elif rec.lane_xy_m.size:
            bounds = rec.lanes()
            polys = [np.concatenate([bounds[i], bounds[i + 1][::-1]])
                     for i in range(0, len(bounds) - 1, 2)]
            ax.add_collection(PolyCollection(polys, facecolors="#bdbdbd", edgecolors="white",
                                             linewidths=0.6, zorder=1))
        else:
            if not clip:
                return
            rows = slice(int(rec.frame_start[clip.start]), int(rec.frame_start[clip.stop - 1]))
            vid, xy = rec.vehicle[rows], rec.centre_m[rows]
            order = np.argsort(vid, kind="stable")
            cuts = np.flatnonzero(np.diff(vid[order])) + 1
            paths = [xy[p] for p in np.split(order, cuts) if len(p) > 1]
            ax.add_collection(LineCollection(paths, colors=TRACE, linewidths=max(3.5 * m2pt, 1),
                                             zorder=1))

    def show(self, frame: int, view: tuple[float, float, float, float]) -> None:
        """Draw frame ``frame`` (an index of the recording) in the view (x0, x1, y0, y1)."""
        rec, rows = self.rec, self.rec.rows(frame)
        flags = rec.flags[rows]
        centre = rec.centre_m[rows].astype(float)
        self.cars.set_verts(rectangles(centre, rec.heading_rad[rows].astype(float),
                                       rec.length_m[rows].astype(float),
                                       rec.width_m[rows].astype(float)))
        risk = rec.risk[rows].astype(float)
        colours = self.cmap(self.norm(np.nan_to_num(risk, nan=0.0)))
        colours[~np.isfinite(risk)] = (0.75, 0.75, 0.75, 1.0)
        self.cars.set_facecolors(colours)
        ctrl, hit = flags & CONTROLLED > 0, flags & COLLIDED > 0
        self.cars.set_edgecolors(np.where(hit[:, None], [[0.9, 0.0, 0.0, 1.0]],
                                          np.where(ctrl[:, None], [[0.0, 0.0, 0.0, 1.0]],
                                                   [[0.5, 0.5, 0.5, 1.0]])))
        self.cars.set_linewidths(np.where(hit | ctrl, 1.4, 0.3))
        size = 14.0 ** 2
        self._mark("intervened", centre[flags & INTERVENED > 0], size)
        self._mark("fallback", centre[flags & FALLBACK > 0], size * 1.4)
        refused = flags & LANE_CHANGE_REFUSED > 0
        head = rec.heading_rad[rows][refused].astype(float)
        side = rec.lane_change[rows][refused].astype(float)
        offset = np.stack([-np.sin(head), np.cos(head)], axis=1) * (side * 3.5)[:, None]
        self._mark("refused", centre[refused] + offset, 30.0)
        t = rec.time_s[frame]
        recent = (rec.collision_frame <= frame) & (
            rec.time_s[rec.collision_frame] >= t - COLLISION_HOLD_S)
        self._mark("collision", rec.collision_xy_m[recent].astype(float), 260.0)
        n_coll = int(np.count_nonzero(rec.collision_frame <= frame))
        self.clock.set_text(f"t = {t:6.1f} s   interventions {self._tally[frame + 1]:>5d}   "
                            f"collisions {n_coll}")
        x0, x1, y0, y1 = view
        self.ax.set_xlim(x0, x1)
        self.ax.set_ylim(y0, y1)

    def _mark(self, key: str, xy: NDArray[Any], size: float) -> None:
        points = xy.reshape(-1, 2)
        self.marks[key].set_offsets(points)
        self.marks[key].set_sizes(np.full(len(points), size))

"""Draw the diagrams of docs/constraints/*.md from the shield's own functions.

Run from the repository root:

    .venv/bin/python docs/figures/make_shield_figures.py

Writes ``longitudinal.png``, ``lane_change.png`` and ``conflict_zone.png`` next to this
script (900 x 500 px). Every number in the figures is computed by ``rarl_safe.shield``
with the default ``ShieldConfig``; the example states (speeds, gaps, distances) are
chosen here and printed in the figures. Deterministic: no randomness, no timestamps.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import FancyBboxPatch, Rectangle

from rarl_safe.shield import barrier
from rarl_safe.shield.config import ShieldConfig
from rarl_safe.shield.conflict import (
    FIRST_COME,
    ConflictRelations,
    _time_to_cover,
    yield_obstacles,
)
from rarl_safe.shield.lane_change import (
    LaneChangeReason,
    _ego_profile,
    admit_lane_changes,
)
from rarl_safe.shield.lateral import FOLLOWER, LEFT, LateralRelations
from rarl_safe.shield.scene import Scene

OUT = Path(__file__).resolve().parent
CFG = ShieldConfig()
CAR_LEN = 4.5
CAR_W = 1.8
SIZE = (9.0, 5.0)
DPI = 100
COLOURS = {"d0": "#4c72b0", "tau": "#dd8452", "brake": "#c44e52", "slack": "#55a868"}
RISK_COLOURS = {0.0: "#2a9d8f", 0.5: "#e9c46a", 1.0: "#e76f51"}


def _car(
    ax: Axes,
    x_rear: float,
    y: float,
    colour: str,
    label: str,
    length: float = CAR_LEN,
    width: float = CAR_W,
) -> None:
    ax.add_patch(
        FancyBboxPatch(
            (x_rear, y - width / 2),
            length,
            width,
            boxstyle="round,pad=0,rounding_size=0.4",
            fc=colour,
            ec="black",
            lw=0.8,
        )
    )
    ax.text(x_rear + length / 2, y, label, ha="center", va="center", fontsize=8, color="white")


def _arrow(ax: Axes, x0: float, x1: float, y: float, text: str, colour: str = "black") -> None:
    ax.annotate("", (x1, y), (x0, y), arrowprops={"arrowstyle": "<->", "color": colour, "lw": 1.0})
    ax.text((x0 + x1) / 2, y + 0.35, text, ha="center", va="bottom", fontsize=8, color=colour)


def _road(ax: Axes, x0: float, x1: float, lanes: int) -> None:
    width = 3.6
    ax.add_patch(Rectangle((x0, -width / 2), x1 - x0, lanes * width, fc="#eeeeee", ec="none"))
    for k in range(lanes + 1):
        y = -width / 2 + k * width
        style = "-" if k in (0, lanes) else "--"
        ax.plot([x0, x1], [y, y], style, color="#888888", lw=0.8)


def _save(fig: plt.Figure, name: str) -> None:
    fig.savefig(OUT / name, dpi=DPI, metadata={"Software": None})
    plt.close(fig)


def longitudinal() -> None:
    """Follower/leader sketch with d_safe split in its terms, and d_safe(v) per risk."""
    v, u, r = 20.0, 15.0, 0.5
    d0 = float(barrier.required_gap_m(0.0, 0.0, r, CFG))  # v = u = 0 leaves only d0
    tau_v = float(CFG.risk.response_time(r)) * v
    d_safe = float(barrier.required_gap_m(v, u, r, CFG))
    brake = d_safe - d0 - tau_v
    gap = 60.0
    h = float(barrier.barrier_m(gap, v, u, r, CFG))

    fig, (ax, ax2) = plt.subplots(
        2, 1, figsize=SIZE, gridspec_kw={"height_ratios": [1.0, 1.7], "hspace": 0.25}
    )
    front = CAR_LEN
    _road(ax, -2.0, front + gap + CAR_LEN + 4.0, 1)
    _car(ax, 0.0, 0.0, "#3a3a8a", "F")
    _car(ax, front + gap, 0.0, "#7a7a7a", "L")
    ax.text(-1.5, 2.4, f"follower v = {v:g} m/s, risk r = {r:g}", fontsize=8, va="bottom")
    ax.text(
        front + gap + CAR_LEN + 3.5,
        2.4,
        f"leader u = {u:g} m/s",
        fontsize=8,
        ha="right",
        va="bottom",
    )
    _arrow(ax, front, front + gap, 0.0, f"gap g = {gap:g} m")
    x = front
    y_bar = -3.4
    for key, length, text in (
        ("d0", d0, f"d0(r)\n{d0:.2f} m"),
        ("tau", tau_v, f"tau(r) v\n{tau_v:.2f} m"),
        ("brake", brake, f"v²/2B_F - u²/2B_L\n{brake:.2f} m"),
        ("slack", h, f"h = g - d_safe\n{h:.2f} m"),
    ):
        ax.add_patch(Rectangle((x, y_bar - 0.5), length, 1.0, fc=COLOURS[key], ec="white"))
        ax.text(x + length / 2, y_bar - 0.8, text, ha="center", va="top", fontsize=7)
        x += length
    ax.text(front - 0.5, y_bar, f"d_safe = {d_safe:.2f} m", ha="right", va="center", fontsize=8)
    ax.set_xlim(-12.0, front + gap + CAR_LEN + 4.0)
    ax.set_ylim(-6.6, 3.6)
    ax.set_aspect("auto")
    ax.axis("off")
    ax.set_title(
        f"Longitudinal barrier (B_F = {CFG.brake_mps2:g}, B_L = {CFG.leader_brake:g} m/s², "
        "default ShieldConfig)",
        fontsize=10,
    )

    speeds = np.linspace(0.0, CFG.speed_max_mps, 161)
    for risk, colour in RISK_COLOURS.items():
        ax2.plot(
            speeds,
            barrier.required_gap_m(speeds, 0.0, risk, CFG),
            "-",
            color=colour,
            label=f"r = {risk:g}, stationary obstacle (u = 0)",
        )
        ax2.plot(
            speeds,
            barrier.required_gap_m(speeds, speeds, risk, CFG),
            "--",
            color=colour,
            label=f"r = {risk:g}, leader at the same speed (u = v)",
        )
    ax2.set_xlabel("follower speed v [m/s]")
    ax2.set_ylabel("d_safe [m]")
    ax2.set_xlim(0.0, CFG.speed_max_mps)
    ax2.set_ylim(bottom=0.0)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7, ncol=2, loc="upper left")
    fig.subplots_adjust(left=0.08, right=0.98, top=0.93, bottom=0.1)
    _save(fig, "longitudinal.png")


def _min_follower_gap(v_f: float, v_ego: float, r: float) -> float:
    """Smallest target-lane follower gap lane_change.py admits (ego on command 0)."""
    t, v_e, x_e = _ego_profile(v_ego, 0.0, CFG)
    comfort = CFG.risk.comfort_brake(r)
    need = barrier.required_gap_m(
        v_f, v_e, r, CFG, follower_brake_mps2=comfort, leader_brake_mps2=comfort
    )
    return float(np.max(need + v_f * t - x_e))


def _admitted(v_f: float, v_ego: float, r: float, foll_gap: float) -> bool:
    """Ask admit_lane_changes itself (uncontrolled follower, no target leader)."""
    lat = LateralRelations(
        pairs=[[0, 1]],
        side=[LEFT],
        role=[FOLLOWER],
        gap_m=[foll_gap],
        allowed=[[False, True], [False, False]],
    )
    scene = Scene([v_ego, v_f], [True, False], np.zeros((0, 2)), [], lateral=lat)
    out = admit_lane_changes(scene, np.array([LEFT, 0]), np.zeros(2), np.full(2, r), CFG)
    return int(out.reason[0]) == LaneChangeReason.ADMITTED


def lane_change() -> None:
    """Ego, target-lane leader and follower with the two gaps; minimum follower gap."""
    v_ego = 20.0
    fig, (ax, ax2) = plt.subplots(
        1, 2, figsize=SIZE, gridspec_kw={"width_ratios": [1.0, 1.15], "wspace": 0.25}
    )
    lane = 3.6
    _road(ax, 0.0, 60.0, 2)
    _car(ax, 19.5, 0.0, "#3a3a8a", "ego", 7.0, 1.6)
    _car(ax, 44.0, lane, "#7a7a7a", "TL", 7.0, 1.6)
    _car(ax, 1.5, lane, "#7a7a7a", "TF", 7.0, 1.6)
    ax.annotate(
        "",
        (36.0, lane - 0.4),
        (26.5, 0.6),
        arrowprops={
            "arrowstyle": "->",
            "color": "#3a3a8a",
            "lw": 1.2,
            "connectionstyle": "arc3,rad=-0.2",
        },
    )
    _arrow(ax, 26.5, 44.0, lane + 1.9, "leader gap", "#c44e52")
    _arrow(ax, 8.5, 19.5, lane + 1.9, "follower gap", "#4c72b0")
    ax.plot([26.5, 26.5], [0.9, lane + 2.1], ":", color="#888888", lw=0.8)
    ax.plot([19.5, 19.5], [0.9, lane + 2.1], ":", color="#888888", lw=0.8)
    ax.text(
        30.0,
        -3.2,
        "leader: h(ego, TL) >= 0\nfollower: gap >= d_safe with b_c(r)\n"
        f"both sampled every dt over {CFG.lane_change_duration_s:g} s",
        ha="center",
        va="top",
        fontsize=8,
    )
    ax.text(1.0, lane + 0.9, "target lane", fontsize=7, color="#555555")
    ax.text(1.0, -1.5, "current lane", fontsize=7, color="#555555")
    ax.set_xlim(0.0, 60.0)
    ax.set_ylim(-7.0, 8.5)
    ax.axis("off")
    ax.set_title("Lane change: the two checked gaps (not to scale)", fontsize=10)

    speeds = np.linspace(0.0, CFG.speed_max_mps, 161)
    for risk in (0.0, 1.0):
        colour = RISK_COLOURS[risk]
        comfort = float(CFG.risk.comfort_brake(risk))
        start = barrier.required_gap_m(
            speeds, v_ego, risk, CFG, follower_brake_mps2=comfort, leader_brake_mps2=comfort
        )
        whole = np.array([_min_follower_gap(s, v_ego, risk) for s in speeds])
        ax2.plot(
            speeds,
            whole,
            "-",
            color=colour,
            label=f"r = {risk:g} (b_c = {comfort:g} m/s²), over the manoeuvre",
        )
        ax2.plot(speeds, start, "--", color=colour, label=f"r = {risk:g}, d_safe at the start")
        for probe in (10.0, 30.0):  # the curve is what admit_lane_changes decides
            need = _min_follower_gap(probe, v_ego, risk)
            if not (
                _admitted(probe, v_ego, risk, need + 1e-6)
                and not _admitted(probe, v_ego, risk, need - 1e-3)
            ):
                raise AssertionError(f"minimum gap at v_f={probe}, r={risk} disagrees")
    ax2.axvline(v_ego, color="#888888", lw=0.8, ls=":")
    ax2.text(v_ego + 0.5, 2.0, f"ego speed {v_ego:g} m/s", fontsize=7, color="#555555")
    ax2.set_xlabel("target-lane follower speed v_f [m/s]")
    ax2.set_ylabel("minimum admissible follower gap [m]")
    ax2.set_xlim(0.0, CFG.speed_max_mps)
    ax2.set_ylim(bottom=0.0)
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=7, loc="upper left")
    ax2.set_title("Ego keeps its speed (command 0), follower at constant speed", fontsize=9)
    fig.subplots_adjust(left=0.02, right=0.98, top=0.92, bottom=0.11)
    _save(fig, "lane_change.png")


def conflict_zone() -> None:
    """Two crossing paths, entry/exit distances, B's stop obstacle and the timing rule."""
    speed = np.array([15.0, 10.0])  # vehicle A (east-bound), vehicle B (north-bound)
    entry = np.array([[10.0, 40.0]])
    exit_ = np.array([[25.0, 55.0]])
    risk = np.zeros(2)
    rel = ConflictRelations([[0, 1]], entry, exit_, [FIRST_COME])
    stops, _rows, gaps = yield_obstacles(rel, speed, np.array([True, True]), risk, CFG)
    reach = _time_to_cover(entry[0], speed, CFG.conflict_other_accel_mps2)
    clear = _time_to_cover(exit_[0], speed, 0.0)
    margin = CFG.risk.conflict_margin(risk)
    if stops[0].tolist() != [False, True]:
        raise AssertionError(f"example expects B to yield, got {stops[0].tolist()}")

    fig, (ax, ax2) = plt.subplots(
        1, 2, figsize=SIZE, gridspec_kw={"width_ratios": [1.0, 1.25], "wspace": 0.2}
    )
    zone = exit_[0, 0] - entry[0, 0] - CAR_LEN  # zone length along A's path
    za, zb = entry[0, 0], entry[0, 1]  # zone starts at these path coordinates
    # A drives along y = 0 from x = 0; B along x = za + zone/2 from y = -(zb + ...).
    xa0 = -CAR_LEN
    x_zone0 = 0.0 + za
    yb_zone0 = 0.0 - zone / 2
    yb0 = yb_zone0 - zb
    ax.add_patch(Rectangle((x_zone0, yb_zone0), zone, zone, fc="#f4d35e", ec="none", alpha=0.6))
    ax.plot([xa0 - 2, x_zone0 + zone + 20], [0, 0], "-", color="#cccccc", lw=14, zorder=0)
    xc = x_zone0 + zone / 2
    ax.plot(
        [xc, xc], [yb0 - CAR_LEN - 2, yb_zone0 + zone + 10], "-", color="#cccccc", lw=14, zorder=0
    )
    ax.add_patch(Rectangle((xa0, -CAR_W / 2), CAR_LEN, CAR_W, fc="#3a3a8a", ec="black"))
    ax.text(xa0 + CAR_LEN / 2, 0, "A", color="white", ha="center", va="center", fontsize=8)
    ax.add_patch(
        Rectangle((xc - CAR_W / 2, yb0 - CAR_LEN), CAR_W, CAR_LEN, fc="#7a3a3a", ec="black")
    )
    ax.text(xc, yb0 - CAR_LEN / 2, "B", color="white", ha="center", va="center", fontsize=8)
    ax.annotate("", (x_zone0, 4.0), (0.0, 4.0), arrowprops={"arrowstyle": "<->", "lw": 0.9})
    ax.text(za / 2, 4.6, f"entry {entry[0, 0]:g} m", ha="center", fontsize=7)
    ax.annotate("", (exit_[0, 0], 10.0), (0.0, 10.0), arrowprops={"arrowstyle": "<->", "lw": 0.9})
    ax.text(exit_[0, 0] / 2, 10.6, f"exit {exit_[0, 0]:g} m (rear out)", ha="center", fontsize=7)
    ax.annotate(
        "", (xc + 3.2, yb_zone0), (xc + 3.2, yb0), arrowprops={"arrowstyle": "<->", "lw": 0.9}
    )
    ax.text(xc + 3.8, (yb0 + yb_zone0) / 2, f"entry {entry[0, 1]:g} m", fontsize=7, va="center")
    ax.annotate(
        "",
        (xc + 9.5, yb0 + exit_[0, 1]),
        (xc + 9.5, yb0),
        arrowprops={"arrowstyle": "<->", "lw": 0.9},
    )
    ax.text(xc + 10.1, yb0 + 0.7 * exit_[0, 1], f"exit {exit_[0, 1]:g} m", fontsize=7)
    ax.plot([xc - 2.4, xc + 2.4], [yb_zone0, yb_zone0], "-", color="#d62828", lw=4)
    ax.text(
        xc - 3.0,
        yb_zone0 - 1.2,
        f"obstacle (B, -1)\ngap {gaps[0]:g} m",
        color="#d62828",
        ha="right",
        va="top",
        fontsize=7,
    )
    ax.text(
        xa0,
        yb0 - CAR_LEN - 3,
        f"A: {speed[0]:g} m/s   B: {speed[1]:g} m/s\nrisk 0, priority FIRST_COME",
        fontsize=7,
        va="top",
    )
    ax.set_xlim(xa0 - 3, x_zone0 + zone + 22)
    ax.set_ylim(yb0 - CAR_LEN - 10, yb_zone0 + zone + 12)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title("Conflict zone: B yields at its entry", fontsize=10)

    names = ("A", "B")
    for k in (0, 1):
        other = 1 - k
        y = 1 - k
        ok = clear[k] + margin[k] <= reach[other]
        ax2.barh(y, clear[k], left=0.0, height=0.35, color="#3a3a8a" if k == 0 else "#7a3a3a")
        ax2.barh(
            y,
            margin[k],
            left=clear[k],
            height=0.35,
            color="#bbbbbb",
            hatch="//",
            edgecolor="#666666",
        )
        ax2.plot([reach[other]] * 2, [y - 0.3, y + 0.3], color="#d62828", lw=2)
        ax2.text(
            reach[other],
            y + 0.33,
            f"{names[other]} earliest arrival {reach[other]:.2f} s",
            color="#d62828",
            fontsize=7,
            ha="center",
            va="bottom",
        )
        verdict = "<=" if ok else ">"
        ax2.text(
            clear[k] + margin[k] + 0.15,
            y - 0.05,
            f"clear {clear[k]:.2f} + margin {margin[k]:g}\n= {clear[k] + margin[k]:.2f} s "
            f"{verdict} {reach[other]:.2f} s",
            fontsize=7,
            va="center",
        )
    ax2.set_yticks([1, 0], [f"{names[0]} clears?", f"{names[1]} clears?"])
    ax2.set_ylim(-0.6, 1.8)
    ax2.set_xlim(0.0, max(clear + margin) + 3.5)
    ax2.set_xlabel("time from now [s]")
    ax2.grid(axis="x", alpha=0.3)
    ax2.set_title(
        f"Timing rule: clear + conflict_margin(r) <= other's earliest arrival\n"
        f"(other accelerating at {CFG.conflict_other_accel_mps2:g} m/s²; "
        f"result: A goes, B stops)",
        fontsize=9,
    )
    fig.subplots_adjust(left=0.02, right=0.98, top=0.88, bottom=0.11)
    _save(fig, "conflict_zone.png")


def main() -> None:
    longitudinal()
    lane_change()
    conflict_zone()
    for name in ("longitudinal.png", "lane_change.png", "conflict_zone.png"):
        print(OUT / name)


if __name__ == "__main__":
    main()

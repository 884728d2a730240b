"""Draw ``comfort.png`` (docs/constraints/comfort.md) from the shield's own functions.

Run from the repository root:

    .venv/bin/python docs/constraints/make_comfort_figure.py

Left: the comfort relation after a lane change (not to scale), with the comfort barrier's
terms for the example state. Right: the ego's smallest admissible command, computed by
``Shield.filter`` on one-relation scenes, versus the gap to its human follower, for risk 0
and 1, next to the comfortable braking ``-b_c(r)`` and the ego's maximum braking. Every number
comes from ``rarl_safe.shield`` with the default ``ShieldConfig``; deterministic.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import FancyBboxPatch

from rarl_safe.shield import Scene, Shield, ShieldConfig
from rarl_safe.shield.comfort import comfort_barrier_m

OUT = Path(__file__).resolve().parent / "comfort.png"
CFG = ShieldConfig()
SPEED = 20.0  # both vehicles [m/s]
RISK_COLOURS = {0.0: "#2a9d8f", 1.0: "#e76f51"}


def bound_curve(gaps: np.ndarray, risk: float) -> np.ndarray:
    """The ego's command when it proposes maximum braking, per gap (the comfort bound, or
    maximum braking where the bound allows it)."""
    shield = Shield(CFG)
    out = []
    for g in gaps:
        scene = Scene([SPEED, SPEED], [False, True], [[0, 1]], [g], comfort=[True])
        res = shield.filter(scene, accel_mps2=[0.0, CFG.accel_min_mps2], risk=[0.0, risk])
        out.append(res.accel_mps2[1])
    return np.array(out)


def main() -> None:
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(9.0, 5.0), dpi=100,
                                   gridspec_kw={"width_ratios": [1.0, 1.2]})
    # Left: follower F (human) behind ego E in the target lane.
    risk, gap = 0.5, 32.0
    h = float(comfort_barrier_m(gap, SPEED, SPEED, risk, CFG))
    d0 = float(CFG.risk.standstill_gap(risk))
    tau_v = float(CFG.risk.response_time(risk)) * SPEED
    ax0.set_xlim(-2, 44)
    ax0.set_ylim(-4, 8)
    ax0.axis("off")
    for y in (-1.8, 1.8, 5.4):
        ax0.plot([-2, 44], [y, y], color="0.6", lw=1, ls="--" if y == 1.8 else "-")
    for x, name, colour in ((0.0, "F (human)", "0.55"), (4.5 + gap, "E (ego)", "#264653")):
        ax0.add_patch(FancyBboxPatch((x, -0.9), 4.5, 1.8, boxstyle="round,pad=0.05",
                                     color=colour))
        ax0.text(x + 2.25, -2.6, name, ha="center", fontsize=9)
    ax0.annotate("", xy=(4.5 + gap, 3.9), xytext=(4.5, 3.9),
                 arrowprops={"arrowstyle": "<->"})
    ax0.text(4.5 + gap / 2, 4.3, f"gap g = {gap:.0f} m", ha="center", fontsize=9)
    x = 4.5
    terms = ((tau_v, f"tau v = {tau_v:.1f}", "#dd8452"), (d0, f"d0 = {d0:.1f}", "#4c72b0"),
             (max(h, 0.0), f"h_c = {h:.1f}", "#55a868"))
    for k, (width, label, colour) in enumerate(terms):
        ax0.add_patch(plt.Rectangle((x, 2.2), width, 1.0, color=colour, alpha=0.8))
        ax0.text(x + width / 2, 3.6 if k == 1 else 1.3, label, ha="center", fontsize=8)
        x += width
    ax0.set_title(f"after the change: u = v = {SPEED:.0f} m/s, ego risk {risk}", fontsize=10)
    ax0.text(21, -3.7, "the ego E leads the human F; its braking is bounded", ha="center",
             fontsize=8)
    ax0.text(21, 7.3, "h_c = g - d0 - tau v - max(0, v^2/2b_c - u^2/2b_c)", ha="center",
             fontsize=8)
    # Right: the comfort bound versus the gap.
    gaps = np.linspace(0.0, 60.0, 241)
    for r, colour in RISK_COLOURS.items():
        ax1.plot(gaps, bound_curve(gaps, r), color=colour, lw=2,
                 label=f"ego's command, risk {r:.0f}")
        ax1.axhline(-float(CFG.risk.comfort_brake(r)), color=colour, ls=":", lw=1.2,
                    label=f"-b_c({r:.0f}) = {-float(CFG.risk.comfort_brake(r)):.1f} m/s²")
    ax1.axhline(CFG.accel_min_mps2, color="0.3", ls="--", lw=1, label="maximum braking")
    ax1.set_xlabel("gap to the human follower [m]")
    ax1.set_ylabel("ego command when it proposes maximum braking [m/s²]")
    ax1.set_title(f"comfort bound, follower and ego at {SPEED:.0f} m/s", fontsize=10)
    ax1.legend(fontsize=7, loc="lower right")
    ax1.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()

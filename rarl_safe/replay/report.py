"""Files of a replay: replay.json, report.md and the PNG plots (written atomically)."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe.replay.analysis import Samples
from rarl_safe.replay.config import ReplayConfig
from rarl_safe.risk.context_features import CONTEXT_NAMES
from scenarios.replay import LaneMap, ReplayScene

PLOTS = ("risk_over_time.png", "interventions.png", "highest_risk.png")


def _atomic_write(path: Path, write: Any, mode: str = "w") -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(mode, dir=path.parent, delete=False,
                                     suffix=path.suffix + ".tmp") as fh:
        write(fh)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(fh.name, 0o666 & ~umask)  # a temporary file is private (0600); results are not
    os.replace(fh.name, path)


def _save(fig: Any, path: Path) -> None:
    import matplotlib.pyplot as plt

    _atomic_write(path, lambda fh: fig.savefig(fh, format="png", dpi=100), mode="wb")
    plt.close(fig)


def plot_risk(s: Samples, dt_s: float, cfg: ReplayConfig, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5))
    vid = np.asarray(s.vehicle)
    risk = np.asarray(s.risk)
    peak = {v: float(risk[vid == v].max()) for v in set(s.vehicle)}
    chosen = sorted(peak, key=lambda v: -peak[v])[: cfg.plot_vehicles]
    time = np.asarray(s.step) * dt_s
    # a distinct colour per line (tab10, then tab10 again dashed): no two lines look alike
    colours = [plt.get_cmap("tab10")(k) for k in range(10)]
    for k, v in enumerate(chosen):
        sel = vid == v
        ax.plot(time[sel], risk[sel], lw=1.3, color=colours[k % 10],
                ls=("-", "--", ":")[(k // 10) % 3], label=f"{v} (peak {peak[v]:.2f})")
    top = max((peak[v] for v in chosen), default=1.0)
    ax.set(xlabel="time [s]", ylabel=f"risk ({cfg.risk_statistic})", ylim=(0.0, top * 1.1),
           title=f"risk over time, the {len(chosen)} riskiest of {len(peak)} vehicles")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, title="vehicle", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    _save(fig, path)


def plot_interventions(s: Samples, summary: dict[str, Any], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    inter = np.asarray(s.intervened)
    size = np.asarray(s.lowered_mps2)[inter]
    # one bin when the sizes (nearly) coincide: 30 bins of a zero range do not exist
    a.hist(size, bins=30 if size.size and np.ptp(size) > 1e-6 else 1, color="tab:red")
    a.set(xlabel="recorded (clipped to actuation) minus shielded acceleration [m/s^2]",
          ylabel="vehicle-steps",
          title=f"{int(inter.sum())} interventions of {inter.size} vehicle-steps")
    levels = summary["interventions_by_risk_level"]
    labels = [f"{lv['risk_from']:g}-{lv['risk_to']:g}" for lv in levels]
    rates = [lv["rate"] or 0.0 for lv in levels]
    b.bar(labels, rates, color="tab:blue")
    for k, lv in enumerate(levels):
        b.text(k, rates[k], str(lv["samples"]), ha="center", va="bottom", fontsize=7)
    b.set(xlabel="risk level", ylabel="intervention rate",
          title="rate by risk (numbers: vehicle-steps)")
    b.tick_params(axis="x", rotation=45)
    fig.tight_layout()
    _save(fig, path)


def plot_highest_risk(scene: ReplayScene, risk: dict[str, float], focus: str,
                      lane_map: LaneMap | None, dt_s: float, path: Path) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize
    from matplotlib.patches import Polygon

    fig, ax = plt.subplots(figsize=(9, 8))
    centre = scene.centre_m
    lo, hi = centre.min(axis=0) - 30.0, centre.max(axis=0) + 30.0
    if lane_map is not None:
        for ll in lane_map.lanelets:
            poly = ll.polygon_m
            if (poly.max(axis=0) < lo).any() or (poly.min(axis=0) > hi).any():
                continue
            ax.add_patch(Polygon(poly, closed=True, fc="0.92", ec="0.6", lw=0.5))
    cmap = plt.get_cmap("viridis")
    values = [risk.get(v, 0.0) for v in scene.ids]
    norm = Normalize(0.0, max(max(values, default=0.0), 1e-3))  # this scene's range
    for f, lead in scene.pairs.tolist():
        ax.annotate("", centre[lead], centre[f],
                    arrowprops={"arrowstyle": "->", "lw": 0.6, "color": "0.4"})
    for i, vid in enumerate(scene.ids):
        h, half_l, half_w = scene.heading_rad[i], scene.length_m[i] / 2, scene.width_m[i] / 2
        fwd, left = np.array([np.cos(h), np.sin(h)]), np.array([-np.sin(h), np.cos(h)])
        corners = np.array([centre[i] + sx * half_l * fwd + sy * half_w * left
                            for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1))])
        ax.add_patch(Polygon(corners, closed=True, fc=cmap(norm(values[i])), zorder=3,
                             ec="red" if vid == focus else "k", lw=2.0 if vid == focus else 0.5))
        # the label beside the car, not over it
        ax.annotate(vid, centre[i], xytext=(7, 7), textcoords="offset points", fontsize=7,
                    zorder=4, bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 1})
    bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.8)
    bar.set_label("risk")
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), aspect="equal", xlabel="x [m]",
           ylabel="y [m]", title=f"highest risk: vehicle {focus} (red outline, risk "
                                 f"{risk.get(focus, 0.0):.2f}), t = {scene.step * dt_s:.1f} s "
                                 f"(segment {scene.segment})\narrows: follower -> leader")
    fig.tight_layout()
    _save(fig, path)


def markdown(summary: dict[str, Any]) -> str:
    """The human-readable report."""
    s = summary
    ctx = s["context"]
    lines = [
        f"# Replay of `{Path(s['file']).name}`", "",
        f"Format {s['format']}, {s['scenario_type']}; {s['vehicles']} vehicles, {s['steps']} "
        f"steps of {s['dt_s']:g} s ({s['segments']} segment(s)), {s['vehicle_steps']} "
        f"vehicle-steps. Dropped rows: {s['dropped_rows'] or 'none'}. Recorded leaders not "
        f"used: {s['recorded_leaders_unused']}.", "",
        "## Risk", "",
        f"Posterior risk ({s['risk_statistic']}) per vehicle-step: mean {s['risk_mean']:.4f}, "
        + ", ".join(f"{k} {v:.4f}" for k, v in s["risk_quantiles"].items()) + ".", "",
        "## The shield, had each human been shielded", "",
        f"Interventions: **{s['interventions']}** of {s['vehicle_steps']} vehicle-steps, rate "
        f"**{s['intervention_rate']:.4f}**; size (recorded acceleration clipped to the "
        "actuation interval, minus the shielded command) "
        + (", ".join(f"{k} {v:.2f}" for k, v in s["intervention_size_mps2"].items())
           + " m/s^2" if s["intervention_size_mps2"] else "none") + ".",
        f"Recorded lane changes: {s['recorded_lane_changes']}, of which the shield would have "
        f"refused {s['lane_changes_refused']}. Reasons: {s['reasons']}.", "",
        "| risk level | vehicle-steps | interventions | rate |", "| --- | --- | --- | --- |"]
    for lv in s["interventions_by_risk_level"]:
        rate = "-" if lv["rate"] is None else f"{lv['rate']:.3f}"
        lines.append(f"| {lv['risk_from']:g}-{lv['risk_to']:g} | {lv['samples']} | "
                     f"{lv['interventions']} | {rate} |")
    lines += ["", "## Barrier violations by the recorded drivers", "",
              f"{s['barrier_violations']} vehicle-steps (of {s['vehicle_steps_with_relations']} "
              f"with a relation; {s['barrier_violation_vehicles']} vehicles) started outside "
              "the shield's safe set (barrier < 0). Worst:", "",
              "| vehicle | t [s] | x, y [m] | speed [m/s] | gap [m] | required [m] | risk |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for v in s["worst_barrier_violations"][:10]:
        lines.append(f"| {v['vehicle']} | {v['time_s']:.1f} | {v['x_m']:.1f}, {v['y_m']:.1f} | "
                     f"{v['speed_mps']:.1f} | {v['gap_m']:.1f} | {v['required_gap_m']:.1f} | "
                     f"{v['risk']:.3f} |")
    lines += ["", "## Context recognition against the recorded motion", ""]
    if ctx.get("samples"):
        lines.append(f"Accuracy **{ctx['accuracy']:.3f}** on {ctx['samples']} vehicle-steps "
                     f"(majority class share {ctx['majority_class_share']:.3f}). Recall by "
                     "derived context: " + ", ".join(
                         f"{k} {v:.3f} ({ctx['support'][k]})" for k, v in ctx["recall"].items())
                     + f". Recognised: {ctx['recognised']}.")
    lines += ["", f"Plots: {', '.join(PLOTS)}. Everything above is in replay.json.", ""]
    return "\n".join(lines)


def write_report(out: Path, summary: dict[str, Any], s: Samples, scenes: list[ReplayScene],
                 lane_map: LaneMap | None, cfg: ReplayConfig, dt_s: float) -> list[Path]:
    """Write every file; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    _atomic_write(out / "replay.json", lambda fh: json.dump(summary, fh, indent=1))
    _atomic_write(out / "report.md", lambda fh: fh.write(markdown(summary)))
    written = [out / "replay.json", out / "report.md"]
    if not s.vehicle:
        return written
    plot_risk(s, dt_s, cfg, out / PLOTS[0])
    plot_interventions(s, summary, out / PLOTS[1])
    top = int(np.argmax(s.risk))
    scene = next(sc for sc in scenes if sc.step == s.step[top] and sc.segment == s.segment[top])
    risk = {v: r for v, r, st, sg in zip(s.vehicle, s.risk, s.step, s.segment, strict=True)
            if st == scene.step and sg == scene.segment}
    plot_highest_risk(scene, risk, s.vehicle[top], lane_map, dt_s, out / PLOTS[2])
    return written + [out / p for p in PLOTS]


__all__ = ["CONTEXT_NAMES", "PLOTS", "markdown", "write_report"]

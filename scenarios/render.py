"""Render a scenario network to a PNG with matplotlib (no GUI): ``python -m scenarios.render``.

Lanes are drawn from the net file via sumolib (sidewalks grey, crossings striped), measurement
loops as red ticks, traffic-light junctions as orange dots. matplotlib is needed only here
(docs extra); nothing else imports this module.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from scenarios.registry import ScenarioSpec, get_spec, list_scenarios

DOCS_DIR = Path(__file__).resolve().parent.parent / "docs" / "scenarios"


def render(scenario_id: str, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import sumolib

    spec = get_spec(scenario_id)
    net = sumolib.net.readNet(str(spec.net_file), withInternal=True, withPedestrianConnections=True)
    zoom = spec.family != "highway-merge"
    fig, axes = plt.subplots(1, 2 if zoom else 1, figsize=(14, 7) if zoom else (12, 3.5),
                             squeeze=False)
    for k, ax in enumerate(axes[0]):
        _draw(ax, net, spec, sumolib)
        if k == 1:
            ax.set_xlim(-60, 60)
            ax.set_ylim(-60, 60)
            ax.set_title("junction (zoom)", fontsize=9)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def _draw(ax: Any, net: Any, spec: ScenarioSpec, sumolib: Any) -> None:
    for edge in net.getEdges():
        func = edge.getFunction()
        for lane in edge.getLanes():
            xs, ys = zip(*lane.getShape(), strict=True)
            ped = lane.allows("pedestrian") and not lane.allows("passenger")
            if func == "crossing":
                ax.plot(xs, ys, color="white", lw=lane.getWidth() * 1.5, ls=(0, (1, 1)),
                        solid_capstyle="butt", zorder=3)
            elif func == "walkingarea":
                continue
            else:
                color = "#b8b8b8" if ped else ("#505050" if func != "internal" else "#6a6a6a")
                ax.plot(xs, ys, color=color, lw=lane.getWidth() * 1.3, solid_capstyle="butt",
                        zorder=2 if func != "internal" else 1)
    for edge_id in spec.measurement_edges:
        for lane in net.getEdge(edge_id).getLanes():
            if lane.allows("passenger"):
                x, y = sumolib.geomhelper.positionAtShapeOffset(lane.getShape(), spec.loop_pos_m)
                ax.plot([x], [y], marker="s", color="red", ms=4, zorder=4)
    for node in net.getNodes():
        if node.getType() == "traffic_light":
            x, y = node.getCoord()
            ax.plot([x], [y], marker="o", color="orange", ms=8, zorder=5)
    ax.set_aspect("equal")
    ax.set_facecolor("#dfe8d8")
    ax.set_title(f"{spec.id}: {spec.description}", fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("ids", nargs="*", default=list_scenarios())
    parser.add_argument("--out-dir", type=Path, default=DOCS_DIR)
    args = parser.parse_args(argv)
    for sid in args.ids:
        print(render(sid, args.out_dir / f"{sid}.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

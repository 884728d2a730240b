"""``rarl-safe render RECORDING --out FILE.gif|FILE.mp4``: a top-down animation of a recording
made with ``--record`` (``rarl-safe shield``, ``rarl-safe replay``): vehicles coloured by
their posterior risk, controlled ones outlined, the shield's interventions, fallbacks and
refused lane changes marked, collisions flagged (docs/render.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    p = subparsers.add_parser(
        "render",
        help="draw a recording (--record) as a top-down GIF or MP4 animation",
        description=__doc__,
    )
    p.add_argument("recording", type=Path, help="recording.npz written by --record")
    p.add_argument("--out", type=Path, required=True,
                   help="animation to write: FILE.gif (Pillow) or FILE.mp4 (needs ffmpeg)")
    p.add_argument("--beside", type=Path, default=None, metavar="OTHER_RECORDING",
                   help="a second recording drawn on the right at the same times (e.g. the "
                        "same seed unshielded: recording_unshielded.npz) (default: none)")
    p.add_argument("--from", type=float, default=None, dest="start_s", metavar="S",
                   help="first simulated second to show (default: the start)")
    p.add_argument("--to", type=float, default=None, dest="end_s", metavar="S",
                   help="last simulated second to show (default: the end)")
    p.add_argument("--follow", default=None, metavar="VEHICLE",
                   help="keep this vehicle id in the centre of the view (default: a fixed "
                        "view of the road, or of where the shield acted on a long road)")
    p.add_argument("--fps", type=float, default=10.0,
                   help="frames per second of the clip (default: 10)")
    p.add_argument("--speedup", type=float, default=2.0,
                   help="simulated seconds per second of clip (default: 2)")
    p.add_argument("--window", type=float, default=160.0, dest="window_m", metavar="M",
                   help="view width in metres when following or windowing (default: 160)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from rarl_safe._progress import StepProgress
    from rarl_safe.recording import load_recording
    from rarl_safe.recording.render import RenderConfig, clip_frames, render

    recs = [load_recording(args.recording)]
    if args.beside is not None:
        recs.append(load_recording(args.beside))
    cfg = RenderConfig(fps=args.fps, speedup=args.speedup, start_s=args.start_s,
                       end_s=args.end_s, follow=args.follow, window_m=args.window_m)
    total = len(clip_frames(recs[0], cfg))
    with StepProgress(total, "render", "frame") as bar:
        frames = render(recs, args.out, cfg, progress=bar.update)
    size_kb = args.out.stat().st_size / 1024
    print(f"wrote {args.out} ({frames} frames at {cfg.fps:g} fps, {size_kb:.0f} KiB)")
    for path, rec in zip([args.recording, args.beside], recs, strict=False):
        events = _collisions(rec)
        if events:  # where to look (--from, --follow)
            more = f" (+{len(events) - 5} more)" if len(events) > 5 else ""
            print(f"collisions in {path}: {'; '.join(events[:5])}{more}")
    return 0


def _collisions(rec: Any) -> list[str]:
    ids = rec.vehicle_ids.tolist()

    def name(k: int) -> str:
        return ids[k] if k >= 0 else "?"

    return [f"t={rec.time_s[f]:.1f} s {name(a)} -> {name(b)}"
            + (f" ({name(c)} at fault)" if c >= 0 else "")
            for f, (a, b), c in zip(rec.collision_frame.tolist(),
                                    rec.collision_vehicles.tolist(),
                                    rec.collision_at_fault.tolist(), strict=True)]

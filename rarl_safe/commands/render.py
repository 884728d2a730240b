"""``rarl-safe render RECORDING --out FILE.gif|FILE.mp4``: a top-down animation of a recording
made with ``--record`` (``rarl-safe shield``, ``rarl-safe replay``): vehicles coloured by
their posterior risk, controlled ones outlined, the shield's interventions, fallbacks and
refused lane changes marked, collisions flagged (docs/render.md)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rarl_safe.commands._arguments import (
    UsageError,
    existing_file,
    finite_float,
    positive_float,
)


def register(subparsers: argparse._SubParsersAction[Any]) -> None:
    p = subparsers.add_parser(
        "render",
        help="draw a recording (--record) as a top-down GIF or MP4 animation",
        description=__doc__,
    )
    p.add_argument("recording", type=existing_file, help="recording.npz written by --record")
    p.add_argument("--out", type=Path, required=True,
                   help="animation to write: FILE.gif (Pillow) or FILE.mp4 (needs ffmpeg)")
    p.add_argument("--beside", type=existing_file, default=None, metavar="OTHER_RECORDING",
                   help="a second recording drawn on the right at the same times (e.g. the "
                        "same seed unshielded: recording_unshielded.npz) (default: none)")
    p.add_argument("--from", type=finite_float, default=None, dest="start_s", metavar="S",
                   help="first simulated second to show (default: the start)")
    p.add_argument("--to", type=finite_float, default=None, dest="end_s", metavar="S",
                   help="last simulated second to show (default: the end)")
    p.add_argument("--follow", default=None, metavar="VEHICLE",
                   help="keep this vehicle id in the centre of the view (default: a fixed "
                        "view of the road, or of where the shield acted on a long road)")
    p.add_argument("--fps", type=positive_float, default=10.0,
                   help="frames per second of the clip (default: 10)")
    p.add_argument("--speedup", type=positive_float, default=2.0,
                   help="simulated seconds per second of clip (default: 2)")
    p.add_argument("--window", type=positive_float, default=160.0, dest="window_m", metavar="M",
                   help="view width in metres when following or windowing (default: 160)")
    p.add_argument("--force", action="store_true",
                   help="replace an existing file at --out")
    p.set_defaults(handler=run)


def _check_out(out: Path, force: bool) -> None:
    """One line for an --out that cannot be the animation, before any work."""
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise UsageError(f"--out {out}: the animation must be a .gif or .mp4 file")
    if out.is_dir():
        raise UsageError(f"--out {out} is a folder; give the animation's file name")
    if out.exists() and not force:
        raise UsageError(f"--out {out} exists; --force replaces it")
    parent = out.parent if str(out.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise UsageError(f"--out {out}: {parent} is a file, not a folder")


def run(args: argparse.Namespace) -> int:
    from rarl_safe._progress import StepProgress
    from rarl_safe.recording import load_recording
    from rarl_safe.recording.render import RenderConfig, clip_frames, render

    _check_out(args.out, args.force)
    if args.start_s is not None and args.end_s is not None and args.end_s <= args.start_s:
        raise UsageError(f"--to {args.end_s:g} must come after --from {args.start_s:g}")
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

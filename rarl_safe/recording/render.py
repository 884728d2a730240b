"""Top-down animation of one recording, or two side by side (``rarl-safe render``).

Headless (matplotlib's Agg). Frames: one per ``speedup / fps`` simulated seconds between
``start_s`` and ``end_s``; a second recording (``--beside``, e.g. the same seed unshielded)
shows its frame nearest in time. View: a window ``window_m`` metres wide following a
vehicle (``follow``), else the part of the road the vehicles use when it is small enough,
else a ``window_m`` window on the junction or, on a long road, where the shield acted or
collisions happened (:func:`fixed_view`). GIF frames are quantised to one fixed palette
without dithering (flat colours compress well) and streamed to Pillow; MP4 needs ffmpeg on
the PATH.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rarl_safe._io import write_atomic
from rarl_safe.recording.panel import MARKERS, Panel, road_bounds
from rarl_safe.recording.recording import COLLIDED, CONTROLLED, INTERVENED, Recording

DPI = 100


@dataclass(frozen=True)
class RenderConfig:
    """What to draw and how big."""

    fps: float = 10.0
    """Frames per second of the clip."""
    speedup: float = 2.0
    """Simulated seconds per second of clip (2: a 60-s run plays in 30 s)."""
    start_s: float | None = None
    """First simulated time to show (None: the recording's start)."""
    end_s: float | None = None
    """Last simulated time to show (None: the recording's end)."""
    follow: str | None = None
    """Vehicle id the view follows (None: a fixed view)."""
    window_m: float = 160.0
    """Width of the view [m] when it follows a vehicle or a long road is windowed."""
    panel_px: tuple[int, int] = (520, 340)
    """Width and height of one panel [pixels]."""

    def __post_init__(self) -> None:
        if not (self.fps > 0 and self.speedup > 0 and self.window_m > 0):
            raise ValueError(f"fps, speedup and window_m must be > 0, got {self.fps}, "
                             f"{self.speedup}, {self.window_m}")
        if (self.start_s is not None and self.end_s is not None
                and self.end_s <= self.start_s):
            raise ValueError(f"--to {self.end_s} must be after --from {self.start_s}")


def clip_frames(rec: Recording, cfg: RenderConfig) -> range:
    """Frame indices of ``rec`` drawn (every ``stride``-th frame of the time range)."""
    t = rec.time_s
    lo = 0 if cfg.start_s is None else int(np.searchsorted(t, cfg.start_s - 1e-9))
    hi = len(t) if cfg.end_s is None else int(np.searchsorted(t, cfg.end_s + 1e-9, "right"))
    if hi <= lo:
        raise ValueError(f"no frame between --from {cfg.start_s} and --to {cfg.end_s}: the "
                         f"recording covers {t[0]:.1f}-{t[-1]:.1f} s" if len(t) else
                         "the recording has no frames")
    stride = max(1, round(cfg.speedup / (cfg.fps * rec.dt_s)))
    return range(lo, hi, stride)


def _nearest(rec: Recording, times: np.ndarray) -> np.ndarray:
    idx = np.clip(np.searchsorted(rec.time_s, times), 0, rec.frames - 1)
    prev = np.clip(idx - 1, 0, rec.frames - 1)
    closer = np.abs(rec.time_s[prev] - times) < np.abs(rec.time_s[idx] - times)
    return np.where(closer, prev, idx)


def _fit(centre: np.ndarray, width_m: float, aspect: float) -> tuple[float, float, float, float]:
    half_w, half_h = width_m / 2, width_m / aspect / 2
    return (centre[0] - half_w, centre[0] + half_w, centre[1] - half_h, centre[1] + half_h)


def _rows(r: Recording, c: range) -> slice:
    return slice(int(r.frame_start[c.start]), int(r.frame_start[c.stop - 1] + 1))


def fixed_view(recs: Sequence[Recording], clips: Sequence[range], cfg: RenderConfig,
               aspect: float) -> tuple[float, float, float, float]:
    """The view of a clip that follows no vehicle: the box of the road the vehicles of the
    clip use (2nd to 98th percentile of their positions, within the road's bounds) when it
    is at most 1.25 ``window_m`` wide at the panel's shape; else a ``window_m`` window centred
    on the road (a compact network: the junction) or, on a long road, on what happened
    (interventions, collisions), else on the controlled vehicles, else on every vehicle."""
    xy = np.concatenate([r.centre_m[_rows(r, c)] for r, c in zip(recs, clips, strict=True)])
    xy = xy.astype(float)
    if not len(xy):
        road = road_bounds(recs[0])
        lo, hi = road if road is not None else (np.zeros(2), np.full(2, cfg.window_m))
        return _fit((lo + hi) / 2, cfg.window_m, aspect)
    lo, hi = np.percentile(xy, 2, axis=0) - 15.0, np.percentile(xy, 98, axis=0) + 15.0
    road = road_bounds(recs[0])
    if road is not None:
        lo, hi = np.maximum(lo, road[0] - 5.0), np.minimum(hi, road[1] + 5.0)
    size = np.maximum(hi - lo, 40.0)
    width = max(size[0], size[1] * aspect) * 1.04
    if width <= 1.25 * cfg.window_m:
        return _fit((lo + hi) / 2, width, aspect)
    if road is not None and 1 / 3 <= (road[1][0] - road[0][0]) / max(
            road[1][1] - road[0][1], 1.0) <= 3:
        return _fit((road[0] + road[1]) / 2, cfg.window_m, aspect)  # a junction: its centre
    spots = []
    for r, c in zip(recs, clips, strict=True):
        rows = _rows(r, c)
        for bit in (INTERVENED | COLLIDED, CONTROLLED):
            sel = r.flags[rows] & bit > 0
            if sel.any():
                spots.append(r.centre_m[rows][sel].astype(float))
                break
        else:
            spots.append(r.centre_m[rows].astype(float))
    return _fit(np.median(np.concatenate(spots), axis=0), cfg.window_m, aspect)


def _follow_centres(rec: Recording, frames: np.ndarray, vehicle: str) -> np.ndarray:
    ids = rec.vehicle_ids.tolist()
    if vehicle not in ids:
        raise ValueError(f"--follow: vehicle {vehicle!r} is not in the recording "
                         f"(it has {len(ids)} vehicles, e.g. {', '.join(ids[:5])})")
    code = ids.index(vehicle)
    out = np.full((len(frames), 2), np.nan)
    for k, f in enumerate(frames.tolist()):
        rows = rec.rows(f)
        hit = np.flatnonzero(rec.vehicle[rows] == code)
        if hit.size:
            out[k] = rec.centre_m[rows][hit[0]]
    seen = np.flatnonzero(np.isfinite(out[:, 0]))
    if not seen.size:
        raise ValueError(f"--follow: vehicle {vehicle!r} is not on the road between "
                         f"{rec.time_s[frames[0]]:.1f} s and {rec.time_s[frames[-1]]:.1f} s")
    for k in range(len(out)):  # before it enters: where it enters; after it leaves: last seen
        if not np.isfinite(out[k, 0]):
            j = seen[np.argmin(np.abs(seen - k))]
            out[k] = out[j]
    return out


def _title(rec: Recording) -> str:
    m = rec.meta
    if m.get("source") == "replay":
        return f"{m.get('file', 'recording')} (replay: what the shield would do)"
    mode = "shielded" if m.get("shielded", True) else "unshielded"
    return f"{mode}: {m.get('scenario', '')}, {m.get('controller', '')}, seed {m.get('seed')}"


def _risk_norm(recs: Sequence[Recording]) -> Any:
    """0 to the clip's 99th percentile (rounded up to 0.05), square-root scaled: most risks
    are a few per cent and would otherwise share one colour."""
    from matplotlib.colors import PowerNorm

    risk = np.concatenate([r.risk for r in recs]).astype(float)
    risk = risk[np.isfinite(risk)]
    top = float(np.percentile(risk, 99.0)) if risk.size else 1.0
    return PowerNorm(0.5, 0.0, min(1.0, max(0.05, math.ceil(top * 20) / 20)))


def _legend(fig: Any, columns: int, controlled: bool) -> None:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    style: dict[str, Any] = {"ls": "none", "ms": 8}
    handles = [
        *([Patch(fc="#9fd39a", ec="k", lw=1.4, label="controlled")] if controlled else []),
        Patch(fc="#9fd39a", ec="0.5", lw=0.3, label="human" if controlled else "vehicle"),
        Line2D([], [], marker="o", mfc="none", mec=MARKERS["intervened"]["edgecolors"],
               label="shield intervened", **style),
        Line2D([], [], marker="s", mfc="none", mec=MARKERS["fallback"]["edgecolors"],
               label="fallback (max braking)", **style),
        Line2D([], [], marker="^", color=MARKERS["refused"]["c"], label="lane change refused",
               **style),
        Line2D([], [], marker="*", color=MARKERS["collision"]["c"], mec="k", ms=11, ls="none",
               label="collision"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=columns, fontsize=7.5, frameon=False,
               handlelength=1.2, columnspacing=1.2)


def render(recs: Sequence[Recording], out: Path, cfg: RenderConfig,
           progress: Callable[[int], None] | None = None) -> int:
    """Write the animation of ``recs`` (one or two) to ``out`` (.gif or .mp4); returns the
    number of frames. ``progress(k)`` after every ``k`` frames drawn."""
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"--out {out}: the animation is written as .gif or .mp4")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ValueError(f"--out {out}: MP4 needs ffmpeg on the PATH and it was not found; "
                         "install ffmpeg or write a .gif")
    clip = clip_frames(recs[0], cfg)
    times = recs[0].time_s[np.asarray(clip)]
    frames = [np.asarray(clip)] + [_nearest(r, times) for r in recs[1:]]
    clips = [range(int(f[0]), int(f[-1]) + 1) for f in frames]
    w_px, h_px = cfg.panel_px
    aspect = w_px / h_px
    n = len(recs)
    foot = 40 if n > 1 else 56  # the legend's rows below the panels [pixels]
    tall = h_px + foot + 20
    fig = plt.figure(figsize=((w_px * n + 70) / DPI, tall / DPI), dpi=DPI)
    norm, cmap = _risk_norm(recs), plt.get_cmap("RdYlGn_r")
    follow = [_follow_centres(r, f, cfg.follow) for r, f in zip(recs, frames, strict=True)] \
        if cfg.follow is not None else None
    view = fixed_view(recs, clips, cfg, aspect) if follow is None else None
    width_m = cfg.window_m if view is None else view[1] - view[0]
    m2pt = w_px / DPI * 72.0 / width_m
    panels = []
    for k, rec in enumerate(recs):
        ax = fig.add_axes(((k * w_px + 4) / (w_px * n + 70), foot / tall,
                           (w_px - 8) / (w_px * n + 70), h_px / tall))
        panels.append(Panel(ax, rec, _title(rec), m2pt, norm, cmap, clips[k]))
    cax = fig.add_axes(((w_px * n + 8) / (w_px * n + 70), (foot + 15) / tall,
                        12 / (w_px * n + 70), (h_px - 30) / tall))
    bar = fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), cax=cax)
    bar.set_label("posterior risk", fontsize=8)
    bar.ax.tick_params(labelsize=7)
    _legend(fig, 6 if n > 1 else 3, any(bool((r.flags & CONTROLLED).any()) for r in recs))

    def draw(k: int) -> None:
        for p, (panel, f) in enumerate(zip(panels, frames, strict=True)):
            v = view if follow is None else _fit(follow[p][k], cfg.window_m, aspect)
            assert v is not None
            panel.show(int(f[k]), v)

    try:
        if suffix == ".gif":
            _write_gif(fig, out, len(times), draw, cfg.fps, cmap, progress)
        else:
            ffmpeg: Any = animation.FFMpegWriter  # (typed for int fps; ffmpeg takes any rate)
            writer = ffmpeg(fps=cfg.fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
            out.parent.mkdir(parents=True, exist_ok=True)
            with writer.saving(fig, str(out), DPI):
                for k in range(len(times)):
                    draw(k)
                    writer.grab_frame()
                    if progress is not None:
                        progress(1)
    finally:
        plt.close(fig)
    return len(times)


def _write_gif(fig: Any, out: Path, count: int, draw: Callable[[int], None], fps: float,
               cmap: Any, progress: Callable[[int], None] | None) -> None:

    from PIL import Image

    def image(k: int) -> Image.Image:
        draw(k)
        fig.canvas.draw()
        return Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[:, :, :3])

    first = image(0)
    # one palette for the whole clip: the first frame's colours, the risk colour map and the
    # markers' colours (absent from the first frame, perhaps)
    from matplotlib.colors import to_rgb

    marks = [to_rgb(v[k]) for v in MARKERS.values() for k in ("c", "edgecolors")
             if isinstance(v.get(k), str) and v[k] != "none"]
    ramp = (np.concatenate([np.asarray(cmap(np.linspace(0, 1, 48)))[:, :3],
                            np.asarray(marks)]) * 255).astype(np.uint8)
    sample = Image.fromarray(np.concatenate([np.asarray(first).reshape(-1, 3),
                                             np.repeat(ramp, 2000, axis=0)]).reshape(-1, 1, 3))
    palette = sample.quantize(colors=128, method=Image.Quantize.MEDIANCUT)

    def frames() -> Iterator[Image.Image]:
        for k in range(1, count):
            img = image(k).quantize(palette=palette, dither=Image.Dither.NONE)
            if progress is not None:
                progress(1)
            yield img

    def writer(tmp: Path) -> None:
        head = first.quantize(palette=palette, dither=Image.Dither.NONE)
        if progress is not None:
            progress(1)
        head.save(tmp, format="GIF", save_all=True, append_images=frames(),
                  duration=round(1000 / fps), loop=0, optimize=False, disposal=1)

    write_atomic(out, writer)

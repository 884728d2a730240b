"""``rarl-safe render``: tiny recordings drawn headless with the expected frames and size."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rarl_safe.cli import main
from rarl_safe.recording import Recorder, Recording
from rarl_safe.recording.render import RenderConfig, clip_frames, fixed_view
from scenarios import get_spec

PIL = pytest.importorskip("PIL.Image")


def tiny(frames: int = 20, net: bool = True, shielded: bool = True) -> Recording:
    """Two cars driving east on the intersection's west approach, the follower controlled
    and closing in (intervened from frame 5, a refused lane change at 8, a collision at 12
    when unshielded)."""
    net_file = get_spec("intersection-v0").net_file if net else None
    rec = Recorder({"scenario": "intersection-v0", "seed": 0, "shielded": shielded,
                    "controller": "careless"}, dt_s=0.1, net_file=net_file)
    for k in range(frames):
        x = np.array([-80.0 + 1.5 * k, -60.0 + 1.0 * k])
        rec.frame(0.1 * k, ["av.0", "h.1"], np.stack([x, [-1.6, -1.6]], axis=1), [0.0, 0.0],
                  [5.0, 4.5], [1.8, 1.8], [15.0, 10.0], risk=[0.02 * k, 0.01],
                  controlled=[True, False], intervened=[shielded and k >= 5, False],
                  lane_change=[1 if k == 8 else 0, 0],
                  lane_change_refused=[shielded and k == 8, False])
        if not shielded and k == 12:
            rec.collision("av.0", "h.1", at_fault="av.0")
    return rec.recording()


def frames_of(path: Path) -> tuple[int, tuple[int, int]]:
    with PIL.open(path) as im:
        return im.n_frames, im.size


def test_tiny_recording_renders_expected_frames_and_size(tmp_path: Path) -> None:
    rec = tiny().save(tmp_path / "rec.npz")
    out = tmp_path / "clip.gif"
    assert main(["render", str(rec), "--out", str(out)]) == 0
    # 20 frames of 0.1 s at 10 fps and speed-up 2: every second frame
    assert frames_of(out) == (10, (590, 416))
    assert main(["render", str(rec), "--out", str(out)]) == 2  # exists: not replaced silently
    assert main(["render", str(rec), "--out", str(out), "--from", "0.5", "--to", "1.4",
                 "--speedup", "1", "--force"]) == 0
    assert frames_of(out)[0] == 10


def test_beside_and_follow(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    a = tiny().save(tmp_path / "a.npz")
    b = tiny(shielded=False).save(tmp_path / "b.npz")
    out = tmp_path / "pair.gif"
    assert main(["render", str(a), "--beside", str(b), "--out", str(out),
                 "--follow", "av.0", "--fps", "5"]) == 0
    assert frames_of(out) == (5, (1110, 400))
    assert "t=1.2 s av.0 -> h.1 (av.0 at fault)" in capsys.readouterr().out


def test_real_data_without_network_renders(tmp_path: Path) -> None:
    rec = tiny(net=False).save(tmp_path / "real.npz")
    out = tmp_path / "real.gif"
    assert main(["render", str(rec), "--out", str(out), "--speedup", "1"]) == 0
    assert frames_of(out)[0] == 20


def test_replay_with_lanelets_renders(tmp_path: Path) -> None:
    base = tiny(net=False)
    rec = Recorder({"source": "replay", "file": "x.xml"}, dt_s=0.1,
                   lanes=[[[-100, 0], [0, 0]], [[-100, -3.5], [0, -3.5]]])  # left, right bound
    for k in range(base.frames):
        rows = base.rows(k)
        rec.frame(float(base.time_s[k]), base.vehicle_ids[base.vehicle[rows]].tolist(),
                  base.centre_m[rows], base.heading_rad[rows], base.length_m[rows],
                  base.width_m[rows], base.speed_mps[rows], risk=base.risk[rows])
    path = rec.recording().save(tmp_path / "lanelets.npz")
    assert main(["render", str(path), "--out", str(tmp_path / "l.gif")]) == 0
    assert frames_of(tmp_path / "l.gif")[0] == 10


def test_view_fits_the_vehicles_on_a_compact_road() -> None:
    rec = tiny()
    cfg = RenderConfig()
    x0, x1, y0, y1 = fixed_view([rec], [clip_frames(rec, cfg)], cfg, 520 / 340)
    assert x0 < -80 and x1 > -41 and y0 < -1.6 < y1 and x1 - x0 < 2 * cfg.window_m


def test_clear_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                      monkeypatch: pytest.MonkeyPatch) -> None:
    from matplotlib import animation

    rec = tiny().save(tmp_path / "rec.npz")
    assert main(["render", str(rec), "--out", str(tmp_path / "x.gif"), "--follow", "nope"]) == 2
    assert "vehicle 'nope' is not in the recording" in capsys.readouterr().err
    assert main(["render", str(rec), "--out", str(tmp_path / "x.avi")]) == 2
    assert ".gif or .mp4" in capsys.readouterr().err
    assert main(["render", str(rec), "--out", str(tmp_path / "x.gif"), "--from", "5"]) == 2
    assert "no frame between --from 5.0" in capsys.readouterr().err
    monkeypatch.setattr(animation.writers, "is_available", lambda name: False)
    assert main(["render", str(rec), "--out", str(tmp_path / "x.mp4")]) == 2
    assert "MP4 needs ffmpeg" in capsys.readouterr().err
    assert main(["render", str(tmp_path / "none.npz"), "--out", str(tmp_path / "x.gif")]) == 2
    assert "no such file" in capsys.readouterr().err

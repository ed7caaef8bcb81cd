"""Tests of jointlab.viz.frames and jointlab.viz.video: headless frames, MP4/GIF files, grids, folders.

Synthetic runs are written to tmp_path (no simulator). Videos are short and small so the file
runs in well under 30 s; the parallel-jobs test is marked slow.
"""

from __future__ import annotations

import jointlab.viz.gl  # noqa: F401  (first: sets MUJOCO_GL before anything imports mujoco)

import json
import os
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

from jointlab.errors import ConfigError, RenderError
from jointlab.viz.frames import ArmFrames, FrameStyle, caption_height
from jointlab.arm.params import ArmParams
from jointlab.io.runs import load_experiment, load_run
from jointlab.io.outputs import _umask
from jointlab.viz.video import (frame_times, grid_shape, probe_backend, render_directory, render_grid, render_run,
                                tiled_cell_shape)

ARM = ArmParams()
BARE = FrameStyle(ghost=False, trail_seconds=0.0, caption=False)
ARM_GEOMS = ("link1", "link2", "joint1", "joint2")


def write_run(folder: Path, name: str, *, duration: float = 1.0, moving: bool = True, offset: float = 0.1) -> Path:
    """A 2R run at 1 ms whose arm swings widely (or stands still); qd = q + offset."""
    t = np.arange(0.0, duration + 5e-4, 1e-3)
    if moving:
        q = np.column_stack([-np.pi / 2 + 1.2 * np.sin(2 * np.pi * t), 0.9 * np.sin(2 * np.pi * t + 1.0)])
    else:
        q = np.tile([-0.4, 0.7], (t.size, 1))
    qd = q + offset
    dq = np.gradient(q, t, axis=0)
    e = qd - q
    blocks = {"q": q, "dq": dq, "qd": qd, "dqd": dq, "e": e, "u": 5 * e, "tau": 20 * e}
    header = ["t"] + [f"{k}{j}" for k in blocks for j in (1, 2)]
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.csv"
    np.savetxt(path, np.column_stack([t, *blocks.values()]), delimiter=",", header=",".join(header), comments="", fmt="%.9g")
    meta = {"controller": name, "experiment": folder.name, "arm": ARM.to_dict(), "complete": True}
    (folder / f"{name}.json").write_text(json.dumps(meta))
    return path


def read_video(path: Path) -> tuple[dict, np.ndarray]:
    """(metadata, frames (K, H, W, 3) uint8) decoded by imageio-ffmpeg."""
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    width, height = meta["size"]
    frames = np.stack([np.frombuffer(b, np.uint8).reshape(height, width, 3) for b in gen])
    return meta, frames


def dilate(mask: np.ndarray, r: int) -> np.ndarray:
    """Binary dilation by a (2r+1)x(2r+1) square."""
    padded = np.pad(mask, r)
    out = np.zeros_like(mask)
    h, w = mask.shape
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            out |= padded[dy:dy + h, dx:dx + w]
    return out


def changed(a: np.ndarray, b: np.ndarray, tol: int = 2) -> np.ndarray:
    return np.abs(a.astype(int) - b.astype(int)).max(axis=2) > tol


# --- backend ----------------------------------------------------------------------------------------
def test_probe_backend() -> None:
    assert probe_backend() in ("egl", "osmesa", os.environ.get("MUJOCO_GL"))
    with pytest.raises(RenderError, match=r"no off-screen OpenGL backend works \(MUJOCO_GL=nosuchgl: .*\); install libegl1") as info:
        probe_backend(("nosuchgl",))
    assert "\n" not in str(info.value)


# --- frames -------------------------------------------------------------------------------------------
def test_frames_deterministic_and_nonblank() -> None:
    q = np.array([-0.4, 0.7])
    with ArmFrames(ARM, (160, 120), BARE) as frames:
        a = frames.render(q)
        a[...] = 0  # a fresh array each call: scribbling on it must not touch the next frame
        b, c = frames.render(q), frames.render(q)
        d = frames.render(q + [0.5, 0.0])
    assert b.shape == (120, 160, 3) and b.dtype == np.uint8
    np.testing.assert_array_equal(b, c)
    assert b.std() > 5
    assert changed(b, d).sum() > 50


def test_ghost_coincides_with_arm_at_zero_error() -> None:
    """qd == q: every pixel the ghost changes lies on (within 2 px of) the arm's silhouette.
    qd != q: the ghost changes many pixels off the arm, all on the silhouette the arm would have
    at qd, and covers most of it."""
    q = np.array([-0.3, 0.9])
    qd = q + [0.7, -0.8]
    with ArmFrames(ARM, (320, 240), FrameStyle(trail_seconds=0.0, caption=False)) as frames:
        arm_ids = frames.geom_ids(*ARM_GEOMS)
        link_ids = frames.geom_ids("link1", "link2")
        sil_q = np.isin(frames.segmentation(q), arm_ids)
        seg_qd = frames.segmentation(qd)
        sil_qd, links_qd = np.isin(seg_qd, arm_ids), np.isin(seg_qd, link_ids)
        plain = frames.render(q, None)
        on_target = frames.render(q, q)
        off_target = frames.render(q, qd)
    assert sil_q.sum() > 200
    ghost_zero = changed(plain, on_target)
    assert ghost_zero.sum() > 50  # the translucent sleeve is visible over the arm
    assert not (ghost_zero & ~dilate(sil_q, 2)).any()
    ghost_off = changed(plain, off_target)
    assert (ghost_off & ~dilate(sil_q, 2)).sum() > 200
    assert not (ghost_off & ~dilate(sil_qd, 2)).any()
    assert (ghost_off & links_qd).sum() > 0.8 * links_qd.sum()


def test_caption_only_touches_its_strip() -> None:
    q = np.array([-0.4, 0.7])
    with ArmFrames(ARM, (160, 120), FrameStyle(ghost=False, trail_seconds=0.0)) as frames:
        a = frames.render(q, caption=("exp · pp", "t = 0.000 s"))
        b = frames.render(q, caption=("exp · pp", "t = 9.999 s"))
        bare = frames.render(q)
    diff_rows = np.nonzero(changed(a, b, 0).any(axis=1))[0]
    assert diff_rows.size and diff_rows.max() < caption_height(120)
    strip = caption_height(120)
    np.testing.assert_array_equal(a[strip:], bare[strip:])


def test_size_above_framebuffer_is_one_line_render_error(tmp_path: Path) -> None:
    run = load_run(write_run(tmp_path / "exp", "pd", duration=0.1))
    with pytest.raises(RenderError, match=r"^size 2000x1200 exceeds the framebuffer 1920x1080") as info:
        render_run(run, ARM, tmp_path / "big.mp4", size=(2000, 1200), progress=False)
    assert "\n" not in str(info.value)
    assert not list(tmp_path.glob("*.mp4")) and not list(tmp_path.glob(".*"))


def test_bad_options(tmp_path: Path) -> None:
    run = load_run(write_run(tmp_path / "exp", "pd", duration=0.1))
    with pytest.raises(ConfigError, match="even width and height"):
        render_run(run, ARM, tmp_path / "a.mp4", size=(161, 120))
    with pytest.raises(ConfigError, match="fps: expected"):
        render_run(run, ARM, tmp_path / "a.mp4", fps=0)
    with pytest.raises(ConfigError, match=r"\.gif with gif=True"):
        render_run(run, ARM, tmp_path / "a.mp4", gif=True)
    with pytest.raises(ConfigError, match="3 joints, run 'pd' has 2"):
        render_run(run, ArmParams.planar(3), tmp_path / "a.mp4")


# --- videos -------------------------------------------------------------------------------------------
def test_frame_times_include_both_ends() -> None:
    np.testing.assert_allclose(frame_times(0.0, 1.0, 20), np.arange(21) / 20)
    assert len(frame_times(0.0, 1.0, 30)) == 31
    assert len(frame_times(0.0, 0.999, 30)) == 30  # the frame at 1.0 s would be past the end


def test_mp4_frames_size_and_motion(tmp_path: Path) -> None:
    """1 s at 20 fps -> 21 frames (t = 0, 0.05, ..., 1.0: both ends, so duration·fps + 1), each
    160x120, not blank, and the arm region changes from frame to frame."""
    run = load_run(write_run(tmp_path / "exp", "pp", duration=1.0))
    out = render_run(run, ARM, tmp_path / "exp" / "pp.mp4", fps=20, size=(160, 120), progress=False)
    assert out.read_bytes()[4:8] == b"ftyp"
    meta, frames = read_video(out)
    assert meta["size"] == (160, 120) and meta["codec"] == "h264"
    assert len(frames) == 21
    assert frames.std() > 10
    below = frames[:, caption_height(120):].astype(int)
    step = np.abs(np.diff(below, axis=0)).mean(axis=(1, 2, 3))
    assert (step > 0.2).all(), step
    assert sorted(p.name for p in (tmp_path / "exp").iterdir()) == ["pp.csv", "pp.json", "pp.mp4"]  # no temp left
    assert out.stat().st_mode & 0o777 == 0o666 & ~_umask()  # not mkstemp's 0600


def test_static_arm_gives_still_frames_below_caption(tmp_path: Path) -> None:
    run = load_run(write_run(tmp_path / "exp", "pd", duration=0.5, moving=False))
    _, frames = read_video(render_run(run, ARM, tmp_path / "pd.mp4", fps=20, size=(160, 120), progress=False))
    below = frames[:, caption_height(120):].astype(int)
    # H.264 is lossy, so identical inputs decode to near-identical frames (the encoder may refine
    # the first frame's quantisation error over the next few): allow a tiny mean difference.
    assert np.abs(np.diff(below, axis=0)).mean(axis=(1, 2, 3)).max() < 0.2


def test_diverged_rows_show_last_finite_pose(tmp_path: Path) -> None:
    path = write_run(tmp_path / "exp", "pp", duration=0.5)
    header = path.read_text().splitlines()[0]
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    table[-100:, 1:] = np.nan  # the last 0.1 s blew up
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.9g")
    run = load_run(path)
    assert not np.isfinite(run.q[-1]).any()
    meta, frames = read_video(render_run(run, ARM, tmp_path / "pp.mp4", fps=10, size=(64, 48), progress=False))
    assert len(frames) == 6 and frames[-1].std() > 5


def test_gif(tmp_path: Path) -> None:
    run = load_run(write_run(tmp_path / "exp", "pp", duration=0.5))
    out = render_run(run, ARM, tmp_path / "pp.gif", fps=10, size=(81, 60), gif=True, progress=False)
    assert out.read_bytes()[:6] == b"GIF89a"
    meta, frames = read_video(out)
    assert meta["size"] == (81, 60) and len(frames) == 6 and frames.std() > 10


def test_failure_midway_leaves_no_file(tmp_path: Path, monkeypatch) -> None:
    run = load_run(write_run(tmp_path / "exp", "pp", duration=0.5))
    calls = {"n": 0}
    original = ArmFrames.render

    def flaky(self, *a, **kw):
        calls["n"] += 1
        if calls["n"] == 4:
            raise RuntimeError("boom")
        return original(self, *a, **kw)

    monkeypatch.setattr(ArmFrames, "render", flaky)
    out_dir = tmp_path / "out"
    with pytest.raises(RuntimeError, match="boom"):
        render_run(run, ARM, out_dir / "pp.mp4", fps=10, size=(64, 48), progress=False)
    assert list(out_dir.iterdir()) == []


def test_grid_size_and_sync(tmp_path: Path) -> None:
    folder = tmp_path / "exp"
    for name, duration in (("fbl", 0.5), ("pd", 1.0), ("pp", 0.5)):
        write_run(folder, name, duration=duration)
    runs = load_experiment(folder)
    assert grid_shape(3) == (2, 2)
    out = render_grid(runs, ARM, tmp_path / "grid.mp4", fps=10, size_per_cell=(96, 64), progress=False)
    meta, frames = read_video(out)
    assert meta["size"] == (192, 128)
    assert len(frames) == 11  # the longest run: 1 s at 10 fps, both ends
    assert frames[:, 64:, 96:].std() < 3  # the empty fourth cell is plain background
    out = render_grid(runs, ARM, tmp_path / "row.mp4", fps=10, size_per_cell=(96, 64), columns=3, progress=False)
    assert read_video(out)[0]["size"] == (288, 64)


def test_render_directory(tmp_path: Path) -> None:
    folder = tmp_path / "exp"
    write_run(folder, "pd", duration=0.3)
    write_run(folder, "pp", duration=0.3)
    with pytest.raises(ConfigError, match=r"controllers: unknown 'lqr'; available: pd, pp"):
        render_directory(folder, controllers=["lqr"])
    files = render_directory(folder, fps=10, size=(96, 64), progress=False)
    assert [f.name for f in files] == ["pd.mp4", "pp.mp4", "grid.mp4"]
    assert all(f.parent == folder / "videos" for f in files)
    cell_w, cell_h, _ = tiled_cell_shape((96, 64))
    assert cell_w == 48 and read_video(files[-1])[0]["size"] == (96, cell_h)  # two cells of half width side by side
    files = render_directory(folder, controllers="pp", fps=10, size=(96, 64), gif=True, progress=False)
    assert [f.name for f in files] == ["pp.gif"]


def _halved(frame: np.ndarray) -> np.ndarray:
    return frame.reshape(frame.shape[0] // 2, 2, frame.shape[1] // 2, 2, 3).mean(axis=(1, 3))


def test_a_folders_grid_is_tiled_from_its_runs_own_frames(tmp_path: Path) -> None:
    """render_directory renders each frame once: the grid's cells are the runs' own video frames
    halved (to codec noise), under a caption strip sized to the cell; a run that ended early
    holds its last frame; every video of one arm is framed by one box (one scale)."""
    from jointlab.viz.video import _shared_boxes

    folder = tmp_path / "exp"
    write_run(folder, "fbl", duration=0.5)  # moves, ends at 0.5 s
    write_run(folder, "pd", duration=1.0, moving=False)  # stands still
    runs = load_experiment(folder)
    boxes = _shared_boxes(runs)
    assert boxes["fbl"] == boxes["pd"]
    files = render_directory(folder, fps=10, size=(192, 128), progress=False)
    own = {f.stem: read_video(f)[1] for f in files if f.stem != "grid"}
    meta, grid = read_video(folder / "videos" / "grid.mp4")
    cell_w, cell_h, strip = tiled_cell_shape((192, 128))
    top = caption_height(128) // 2
    assert len(own["fbl"]) == 6 and len(own["pd"]) == 11 and len(grid) == 11
    assert grid[:, :strip].mean() < 70  # the cells' caption strips: dark, with light text
    assert grid[:, :strip].max() > 200
    for k in range(11):
        for i, name in enumerate(("fbl", "pd")):
            got = grid[k, strip:cell_h, i * cell_w:(i + 1) * cell_w].astype(float)
            mine = _halved(own[name][min(k, len(own[name]) - 1)].astype(float))[top:top + cell_h - strip]
            other = _halved(own["pd" if name == "fbl" else "fbl"][min(k, 5)].astype(float))[top:top + cell_h - strip]
            off = (np.abs(got - mine).max(axis=2) > 48).mean()  # share of pixels off by more than codec noise
            assert off < 0.015, (k, name, off)
            if name == "fbl":  # the moving arm's cell is its own frame (held after its end), not the other's
                assert (np.abs(got - other).max(axis=2) > 48).mean() > 2 * off


def test_render_directory_needs_arm_metadata(tmp_path: Path) -> None:
    folder = tmp_path / "exp"
    write_run(folder, "pd", duration=0.1)
    (folder / "pd.json").write_text(json.dumps({"controller": "pd"}))
    with pytest.raises(ConfigError, match=r"pd\.json: no 'arm' object"):
        render_directory(folder, progress=False)


@pytest.mark.slow
def test_render_directory_parallel_matches_serial(tmp_path: Path) -> None:
    folder = tmp_path / "exp"
    for name in ("fbl", "pd", "pp"):
        write_run(folder, name, duration=0.3)
    serial = {f.name: read_video(f)[1] for f in render_directory(folder, fps=10, size=(96, 64), progress=False)}
    parallel = render_directory(folder, fps=10, size=(96, 64), jobs=2, progress=False)
    assert [f.name for f in parallel] == list(serial)
    for f in parallel:
        np.testing.assert_array_equal(read_video(f)[1], serial[f.name])


def _caption_reference(frame: np.ndarray, lines: tuple[str, ...]) -> np.ndarray:
    """The caption drawn as it was, with Pillow on the whole frame (the fast path draws the strip
    only, from a cached strip holding the first line)."""
    from PIL import Image, ImageDraw

    from jointlab.viz.frames import CAPTION_MIN_PX, _caption_px, _font

    h, w = frame.shape[:2]
    px, strip = _caption_px(h), caption_height(h)
    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    draw.rectangle((0, 0, w, strip - 1), fill=(20, 20, 24))
    size = px
    while size > CAPTION_MIN_PX - 2 and max(draw.textlength(text, font=_font(size)) for text in lines) > w - 10:
        size -= 1
    for k, text in enumerate(lines):
        draw.text((5, 3 + k * (px + 3)), text, fill=(255, 255, 255) if k == 0 else (225, 225, 225), font=_font(size),
                  stroke_width=1 if k == 0 and size >= 12 else 0, stroke_fill=(20, 20, 24))
    return np.asarray(image)


@pytest.mark.parametrize("size", [(640, 480), (320, 240), (96, 64), (1280, 720)])
def test_caption_has_the_pixels_of_one_drawn_on_the_whole_frame(size) -> None:
    from jointlab.viz.frames import draw_caption

    rng = np.random.default_rng(size[0])
    frame = rng.integers(0, 256, (size[1], size[0], 3), dtype=np.uint8)
    for k in range(5):  # the same title (cached strip), another second line each frame
        lines = ("tracking · a rather long controller name", f"t {k / 30:.3f} s  |e| {rng.random() * 1e-3:.3g} rad")
        np.testing.assert_array_equal(draw_caption(frame, lines), _caption_reference(frame, lines))
    assert draw_caption(frame, lines) is not frame


def test_a_renderer_kept_open_draws_what_a_new_one_draws(tmp_path: Path) -> None:
    """render_directory's tasks keep one renderer per plant and size open for the next video
    (opening one costs about 15 frames): a video drawn with it after another run's is the video
    a new renderer draws."""
    folder = tmp_path / "exp"
    first = load_run(write_run(folder, "pd", duration=0.4, offset=0.3))
    second = load_run(write_run(folder, "pp", duration=0.3, moving=False))
    with ArmFrames(ARM, (96, 64)) as frames:
        render_run(first, ARM, tmp_path / "a.mp4", fps=10, size=(96, 64), frames=frames, progress=False)
        kept = render_run(second, ARM, tmp_path / "b_kept.mp4", fps=10, size=(96, 64), frames=frames, progress=False)
        with pytest.raises(ConfigError, match=r"frames: an ArmFrames of 96x64, 2 joints and its style; expected 64x48"):
            render_run(second, ARM, tmp_path / "c.mp4", fps=10, size=(64, 48), frames=frames, progress=False)
        assert frames.render(np.zeros(2)).shape == (64, 96, 3)  # still open: the caller's to close
    new = render_run(second, ARM, tmp_path / "b_new.mp4", fps=10, size=(96, 64), progress=False)
    np.testing.assert_array_equal(read_video(kept)[1], read_video(new)[1])

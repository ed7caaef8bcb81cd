"""Videos of a robot given by MJCF (the 7R iiwa 14): per-run and grid videos from run files whose
JSON has ``"robot": {"mjcf": ...}`` and ``"arm": null``; the ghost at q_d for a general arm."""

from __future__ import annotations

import jointlab.viz.gl  # noqa: F401  (first: sets MUJOCO_GL before anything imports mujoco)

import json
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

from jointlab.arm import iiwa
from jointlab.errors import ConfigError
from jointlab.viz.frames import ArmFrames, FrameStyle
from jointlab.viz.video import render_directory

HOME = np.array(iiwa.HOME)


def write_robot_run(folder: Path, name: str, *, mjcf: str, duration: float = 0.5) -> Path:
    t = np.arange(0.0, duration + 5e-4, 1e-3)
    wave = np.sin(2 * np.pi * t / duration)[:, None]
    q = HOME + 0.8 * wave * np.array([1.0, 0.4, 0.5, 0.6, 0.5, 0.5, 0.5])
    qd = q + 0.15
    dq = np.gradient(q, t, axis=0)
    e = qd - q
    blocks = {"q": q, "dq": dq, "qd": qd, "dqd": dq, "e": e, "u": 0.1 * e, "tau": 16 * e}
    header = ["t"] + [f"{k}{j}" for k in blocks for j in range(1, 8)]
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.csv"
    np.savetxt(path, np.column_stack([t, *blocks.values()]), delimiter=",", header=",".join(header), comments="", fmt="%.9g")
    meta = {"controller": name, "experiment": folder.name, "arm": None,
            "robot": {"mjcf": mjcf, "urdf": str(iiwa.URDF_PATH)}, "complete": True}
    (folder / f"{name}.json").write_text(json.dumps(meta))
    return path


def read_video(path: Path) -> np.ndarray:
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    width, height = meta["size"]
    return np.stack([np.frombuffer(b, np.uint8).reshape(height, width, 3) for b in gen])


def test_robot_videos_render_decode_and_move(tmp_path: Path) -> None:
    exp = tmp_path / "iiwa"
    write_robot_run(exp, "pd", mjcf=str(iiwa.MJCF_PATH))
    write_robot_run(exp, "pp", mjcf=str(iiwa.MJCF_PATH))
    paths = render_directory(exp, fps=10, size=(160, 120), progress=False)
    assert [p.name for p in paths] == ["pd.mp4", "pp.mp4", "grid.mp4"]
    frames = read_video(exp / "videos" / "pd.mp4")
    assert frames.shape == (6, 120, 160, 3)  # 0.5 s at 10 fps, both ends
    assert frames.std() > 5
    # the arm moves: consecutive frames differ well beyond codec noise
    diffs = [np.mean(np.abs(frames[k + 1].astype(int) - frames[k].astype(int)).max(axis=2) > 20) for k in range(5)]
    assert min(diffs) > 0.002
    grid = read_video(exp / "videos" / "grid.mp4")
    from jointlab.viz.video import tiled_cell_shape

    _, cell_h, _ = tiled_cell_shape((160, 120))
    assert grid.shape[1:] == (cell_h + cell_h % 2, 160, 3)  # two cells of half width side by side


def test_relative_mjcf_path_is_found_beside_the_run(tmp_path: Path) -> None:
    exp = tmp_path / "iiwa"
    (exp).mkdir()
    (exp / "plant.xml").write_text(iiwa.iiwa_mjcf())
    write_robot_run(exp, "pd", mjcf="plant.xml", duration=0.2)
    (path,) = render_directory(exp, fps=5, size=(64, 48), progress=False)
    assert read_video(path).shape[0] == 2


def test_missing_mjcf_is_one_config_error(tmp_path: Path) -> None:
    exp = tmp_path / "iiwa"
    write_robot_run(exp, "pd", mjcf=str(tmp_path / "none.xml"), duration=0.1)
    with pytest.raises(ConfigError, match=r"robot\.mjcf: no such file"):
        render_directory(exp, fps=5, size=(64, 48), progress=False)


def test_ghost_of_a_general_arm() -> None:
    """At q_d = q the (shrunk) ghost hides inside the arm; apart, it draws a second arm where the
    arm is not."""
    style = FrameStyle(trail_seconds=0.0, caption=False)
    with ArmFrames(iiwa.MJCF_PATH, (160, 120), style) as frames:
        bare = frames.render(HOME)
        same = frames.render(HOME, HOME)
        apart = frames.render(HOME, HOME + np.array([0.8, 0.5, 0, 0.6, 0, 0, 0]))
        seg = frames.segmentation(HOME)
        moving = np.flatnonzero(frames.model.geom_bodyid >= 2)  # link1..link7 (base is body 1)
    arm = np.isin(seg, moving)
    changed = lambda a, b: np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 10  # noqa: E731
    assert changed(same, bare).mean() < 1e-3
    assert changed(apart, bare)[~arm].mean() > 0.005
    assert frames.n == 7

"""Headless MP4/GIF videos of recorded runs: the arm, a ghost at q_d, the tip trail, a caption.

Frames are sampled from the recorded 1 ms trajectory, not re-simulated: frame k shows the row
nearest to t = t0 + k/fps, for k = 0..floor(duration·fps), so a run of duration T [s] gives
floor(T·fps) + 1 frames (both ends included). Videos are H.264 MP4 (even width and height
needed) or GIF, streamed to ffmpeg (imageio-ffmpeg's binary) and written under a temporary name
first, then renamed, so no half-written file is left under the final name.

Rendering is off-screen: the GL backend is the user's ``MUJOCO_GL``, else a headless one picked
when the first renderer is made (:mod:`jointlab.viz.gl`); the environment is left as it was.
"""

from __future__ import annotations

from jointlab.viz import gl as _gl

import concurrent.futures
import contextlib
import functools
import logging
import math
import sys
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from jointlab.viz.gl import probe_backend
from jointlab.viz.workers import worker_pool
from jointlab.io.outputs import publish, temporary_sibling
from jointlab.errors import ConfigError, RenderError
from jointlab.viz.frames import (ArmFrames, FrameStyle, PlantSource, caption_height, draw_caption, gl_failure_message,
                                 plant_joint_count)
from jointlab.arm.params import ArmParams
from jointlab.io.runs import RunData, load_run, load_runs

__all__ = ["probe_backend", "render_run", "render_grid", "tile_grid", "render_directory", "frame_times", "check_renderer"]

#: Spacing of the tip-trail points [s].
TRAIL_STEP = 0.02
GRID_FILE = "grid"
_GRID_BACKGROUND = 40


# --- checks ---------------------------------------------------------------------------------------
def _check_fps(fps: float) -> float:
    from jointlab.schema.core import FPS, validate_value

    return validate_value(FPS, fps, where="fps")


def _check_size(size: Sequence[int], *, gif: bool, what: str = "size") -> tuple[int, int]:
    from jointlab.schema.core import is_whole

    if not isinstance(size, (tuple, list)) or len(size) != 2 or not all(is_whole(v) for v in size):
        raise ConfigError(f"{what}: expected (width, height) in pixels, got {size!r}")
    width, height = int(size[0]), int(size[1])
    if width < 16 or height < 16:
        raise ConfigError(f"{what}: expected at least 16x16 pixels, got {width}x{height}")
    if not gif and (width % 2 or height % 2):
        raise ConfigError(f"{what}: H.264 MP4 needs an even width and height, got {width}x{height}")
    return width, height


def _check_out(out_path: str | Path, gif: bool) -> Path:
    out = Path(out_path)
    if gif and out.suffix.lower() != ".gif":
        raise ConfigError(f"out_path: expected a name ending in .gif with gif=True, got {out.name!r}")
    if not gif and out.suffix.lower() == ".gif":
        raise ConfigError(f"out_path: {out.name!r} ends in .gif; pass gif=True for a GIF")
    return out


@functools.lru_cache(maxsize=1)
def check_renderer() -> str:
    """Open and close a tiny off-screen renderer in this process; return the backend name.

    Raises :class:`RenderError` with one line (what failed and the fix) if it cannot. Cached.
    """
    import mujoco  # noqa: PLC0415

    model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
    try:
        with _gl.renderer(model, height=16, width=16) as renderer:
            renderer.update_scene(mujoco.MjData(model))
            renderer.render()
    except Exception as exc:  # noqa: BLE001
        raise RenderError(gl_failure_message(exc)) from None
    return _gl.active_backend()


# --- sampling -------------------------------------------------------------------------------------
def frame_times(t0: float, t_end: float, fps: float) -> np.ndarray:
    """Frame times t0 + k/fps [s] for k = 0..floor((t_end - t0)·fps)."""
    count = int(math.floor((t_end - t0) * fps + 1e-9)) + 1
    return t0 + np.arange(count) / fps


def _nearest_rows(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Index of the row of ``t`` nearest each of ``times`` (clipped to the run)."""
    right = np.clip(np.searchsorted(t, times), 1, len(t) - 1) if len(t) > 1 else np.zeros(len(times), int)
    if len(t) == 1:
        return right
    left = right - 1
    return np.where(np.abs(times - t[left]) <= np.abs(t[right] - times), left, right)


def _shown_rows(run: RunData, times: np.ndarray) -> np.ndarray:
    """The row each frame time shows: the nearest, or for a run that blew up and ends in
    non-finite rows, the last finite pose before it (ConfigError if there is none)."""
    finite = np.isfinite(run.q).all(axis=1)
    last_finite = np.maximum.accumulate(np.where(finite, np.arange(len(finite)), -1))
    if last_finite[-1] < 0:
        raise ConfigError(f"run {run.name!r}: no row with finite joint positions to draw")
    rows = _nearest_rows(run.t, times)
    return np.where(last_finite[rows] >= 0, last_finite[rows], int(np.argmax(finite)))


def _caption_lines(run: RunData, title: str, row: int, time: float) -> tuple[str, str]:
    """A frame's caption: ``title``, then the time of the row shown [s] ("ended" once ``time``
    is past the run's end) and |e| there [rad]."""
    err = float(np.linalg.norm(run.e[row]))
    ended = " (ended)" if time > run.t[-1] + 1e-9 else ""
    return title, f"t {run.t[row]:.3f} s{ended}  |e| {err:.3g} rad"


class _Track:
    """What one run shows at each frame time: rows, trail points, caption lines."""

    def __init__(self, run: RunData, frames: ArmFrames, times: np.ndarray, *, title: str):
        self.run = run
        finite = np.isfinite(run.q).all(axis=1)
        self.rows = _shown_rows(run, times)
        self.times = times
        self.title = title if run.complete else f"{title} (incomplete)"
        self.trail_seconds = frames.style.trail_seconds
        if self.trail_seconds > 0:
            trail_times = np.arange(run.t[0], run.t[-1] + TRAIL_STEP / 2, TRAIL_STEP)
            trail_rows = _nearest_rows(run.t, trail_times)
            self.trail_rows = trail_rows[finite[trail_rows]]
            self.trail_t = run.t[self.trail_rows]
            self.trail_tip = frames.tip_positions(run.q[self.trail_rows])
            self.current_tip = frames.tip_positions(run.q[self.rows])

    def inputs(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, tuple[str, str]]:
        row = self.rows[k]
        t_row = self.run.t[row]
        trail = None
        if self.trail_seconds > 0:
            lo = np.searchsorted(self.trail_t, t_row - self.trail_seconds, side="right")
            hi = np.searchsorted(self.trail_t, t_row, side="right")
            trail = np.vstack([self.trail_tip[lo:hi], self.current_tip[k][None]])
        lines = _caption_lines(self.run, self.title, row, self.times[k])
        qd = self.run.qd[row]
        return self.run.q[row], (qd if np.isfinite(qd).all() else None), trail, lines


# --- encoding -------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def _mediapy():
    import imageio_ffmpeg  # noqa: PLC0415
    import mediapy  # noqa: PLC0415

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    return mediapy


class _AtomicVideo:
    """Stream frames to ffmpeg under a temp name in the target folder; rename on success."""

    def __init__(self, out: Path, shape_hw: tuple[int, int], fps: float, gif: bool):
        self.out, self.shape, self.fps, self.gif = out, shape_hw, fps, gif

    def __enter__(self) -> "_AtomicVideo":
        self.tmp = temporary_sibling(self.out)
        codec = "gif" if self.gif else "h264"
        try:
            self.writer = _mediapy().VideoWriter(self.tmp, self.shape, codec=codec, fps=self.fps)
            self.writer.__enter__()
        except Exception as exc:
            self.tmp.unlink(missing_ok=True)
            raise RenderError(f"{self.out}: could not start ffmpeg: {exc}") from None
        return self

    def add(self, frame: np.ndarray) -> None:
        self.writer.add_image(frame)

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.writer.__exit__(exc_type, exc, tb)
        except Exception as err:  # ffmpeg failed while finishing
            self.tmp.unlink(missing_ok=True)
            if exc_type is None:
                raise RenderError(f"{self.out}: ffmpeg failed: {str(err).strip().splitlines()[0]}") from None
            return
        if exc_type is None:
            publish(self.tmp, self.out)
        else:
            self.tmp.unlink(missing_ok=True)


def _progress(total: int, desc: str, enabled: bool):
    from tqdm import tqdm  # noqa: PLC0415

    return tqdm(total=total, desc=desc, unit="frame", leave=False,
                disable=not enabled or not sys.stderr.isatty())


# --- public API -----------------------------------------------------------------------------------
def render_run(
    run: RunData,
    params: PlantSource,
    out_path: str | Path,
    *,
    fps: float = 30,
    size: tuple[int, int] = (640, 480),
    caption: str | None = None,
    gif: bool = False,
    progress: bool = True,
    style: FrameStyle = FrameStyle(),
    box: tuple[float, float, float, float] | None = None,
    frames: ArmFrames | None = None,
) -> Path:
    """Write a video of ``run`` on the arm ``params`` (the plant's) to ``out_path``; return it.

    Args:
        run: the recorded run; q drives the arm, qd the ghost, e the caption's |e| [rad].
        params: the plant: a planar arm (``ArmParams.from_dict(metadata["arm"])``) or the path
            of its MJCF file (``metadata["robot"]["mjcf"]``); n must match the run.
        out_path: ``.mp4`` (H.264), or ``.gif`` with ``gif=True``.
        fps: frames per second; frame k shows the row nearest t0 + k/fps.
        size: (width, height) [px], at most the MJCF framebuffer (1920x1080); even for MP4.
        caption: first caption line; default "<experiment> · <controller>".
        gif: write a GIF instead of an MP4.
        progress: show a tqdm bar of frames (only on a terminal).
        style: ghost / trail / caption / shadows switches.
        box: a planar arm's x-z box to frame (x_min, x_max, z_min, z_max) [m]; default the
            box the run's links and targets sweep. :func:`render_directory` passes the box of
            all the folder's runs on that arm, so its videos (and their grid) share one scale.
        frames: an open :class:`ArmFrames` of ``params`` at ``size`` and ``style`` to draw with
            (left open, for the next video: opening a renderer costs about as much as 15
            frames at 640x480); default a new one, closed at the end.
    Raises:
        ConfigError: bad fps, size or name, or an arm whose joint count differs from the run's.
        RenderError: no GL context, size above the framebuffer, or ffmpeg failure (one line).
    """
    fps = _check_fps(fps)
    size = _check_size(size, gif=gif)
    out = _check_out(out_path, gif)
    n = plant_joint_count(params)
    if n != run.n:
        raise ConfigError(f"params: the arm has {n} joints, run {run.name!r} has {run.n}")
    title = caption if caption is not None else " · ".join(x for x in (run.experiment, run.name) if x)
    times = frame_times(float(run.t[0]), float(run.t[-1]), fps)
    if frames is not None and (frames.size != size or frames.style != style or frames.n != n):
        raise ConfigError(f"frames: an ArmFrames of {frames.size[0]}x{frames.size[1]}, {frames.n} joints and its style; "
                          f"expected {size[0]}x{size[1]}, {n} joints and style {style}")
    with (contextlib.nullcontext(frames) if frames is not None else ArmFrames(params, size, style)) as frames:
        if frames.planar:  # frame what the arm and its target sweep, not the whole disc of its reach
            frames.frame_box(box if box is not None else frames.motion_box(run.q, run.qd))
        track = _Track(run, frames, times, title=title)
        with _AtomicVideo(out, (size[1], size[0]), fps, gif) as sink, _progress(len(times), run.name, progress) as bar:
            for k in range(len(times)):
                q, qd, trail, lines = track.inputs(k)
                sink.add(frames.render(q, qd, trail=trail, caption=lines))
                bar.update(1)
    return out


def grid_shape(count: int, columns: int | None = None) -> tuple[int, int]:
    """(rows, columns) of a grid of ``count`` cells; columns default to ceil(sqrt(count))."""
    if columns is None:
        columns = max(1, math.ceil(math.sqrt(count)))
    from jointlab.schema.core import Count, validate_value

    columns = validate_value(Count, columns, where="columns")
    columns = min(columns, count)
    return math.ceil(count / columns), columns


def render_grid(
    runs: Mapping[str, RunData],
    params: PlantSource | Mapping[str, PlantSource],
    out_path: str | Path,
    *,
    fps: float = 30,
    size_per_cell: tuple[int, int] = (320, 240),
    columns: int | None = None,
    gif: bool = False,
    progress: bool = True,
    style: FrameStyle = FrameStyle(),
) -> Path:
    """Write a grid video of all ``runs`` side by side, in sync, each cell captioned.

    The time base runs from the earliest start to the latest end; a run that ended early holds
    its last pose ("ended" in its caption). ``params`` is one arm for all runs or one per name.
    Output size: (columns·cell width) x (rows·cell height) [px].
    """
    if not runs:
        raise ConfigError("runs: expected at least one run, got none")
    fps = _check_fps(fps)
    cell = _check_size(size_per_cell, gif=True, what="size_per_cell")
    out = _check_out(out_path, gif)
    rows, cols = grid_shape(len(runs), columns)
    width, height = cols * cell[0], rows * cell[1]
    if not gif and (width % 2 or height % 2):
        raise ConfigError(f"size_per_cell: the grid is {width}x{height}; H.264 MP4 needs an even width and height")
    arms = {name: (params[name] if isinstance(params, Mapping) else params) for name in runs}
    for name, run in runs.items():
        n = plant_joint_count(arms[name])
        if n != run.n:
            raise ConfigError(f"params: the arm for {name!r} has {n} joints, the run has {run.n}")
    t0 = min(float(r.t[0]) for r in runs.values())
    t_end = max(float(r.t[-1]) for r in runs.values())
    times = frame_times(t0, t_end, fps)
    renderers: dict[PlantSource, ArmFrames] = {}
    try:
        for arm in dict.fromkeys(arms.values()):
            renderers[arm] = ArmFrames(arm, cell, style).__enter__()
        for arm, frames in renderers.items():  # one framing per arm: its cells compare at one scale
            if frames.planar:
                mine = [run for name, run in runs.items() if arms[name] == arm]
                frames.frame_box(frames.motion_box(*(r.q for r in mine), *(r.qd for r in mine)))
        tracks = [(renderers[arms[name]], _Track(run, renderers[arms[name]], times, title=name)) for name, run in runs.items()]
        canvas = np.full((height, width, 3), _GRID_BACKGROUND, np.uint8)
        with _AtomicVideo(out, (height, width), fps, gif) as sink, _progress(len(times), "grid", progress) as bar:
            for k in range(len(times)):
                for i, (frames, track) in enumerate(tracks):
                    r, c = divmod(i, cols)
                    q, qd, trail, lines = track.inputs(k)
                    canvas[r * cell[1]:(r + 1) * cell[1], c * cell[0]:(c + 1) * cell[0]] = frames.render(q, qd, trail=trail, caption=lines)
                sink.add(canvas)
                bar.update(1)
    finally:
        for frames in renderers.values():
            frames.__exit__(None, None, None)
    return out


class _SizeNote(logging.Filter):
    """Drops imageio-ffmpeg's warning that the frames read are smaller than the source: asked for."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "is different from the source frame size" not in record.getMessage()


def _decoded_halves(path: Path):
    """(width, height) of the video at ``path`` and a generator of its frames at half that width
    and height, (H/2, W/2, 3) uint8: ffmpeg decodes and halves them (the ``area`` filter: the mean
    of each 2x2 block), so only a quarter of the pixels cross the pipe."""
    import imageio_ffmpeg  # noqa: PLC0415

    gen = imageio_ffmpeg.read_frames(str(path), output_params=["-vf", "scale=iw/2:ih/2:flags=area"])
    note = _SizeNote()
    logger = logging.getLogger("imageio_ffmpeg")
    logger.addFilter(note)
    try:
        meta = next(gen)
    except Exception as exc:  # noqa: BLE001
        gen.close()
        raise RenderError(f"{path}: cannot be read back as a video: {(str(exc).strip().splitlines() or ['?'])[0]}") from None
    finally:
        logger.removeFilter(note)
    width, height = meta["size"]

    def frames():
        for raw in gen:
            yield np.frombuffer(raw, np.uint8).reshape(height, width, 3)

    return tuple(int(v) for v in meta["source_size"]), gen, frames()


def tiled_cell_shape(size: tuple[int, int]) -> tuple[int, int, int]:
    """(cell width, cell height, cell caption strip) [px] of a grid tiled from videos of ``size``
    (width, height) by :func:`tile_grid`: half the width; the halved frame below its own caption
    strip, under a strip sized to the cell (:func:`~jointlab.viz.frames.caption_height` of the
    cell's height, as a cell :func:`render_grid` renders)."""
    width, height = size
    body = height // 2 - caption_height(height) // 2
    strip = caption_height(height // 2)
    for _ in range(64):  # the strip grows with the cell's height, which grows with the strip
        grown = caption_height(body + strip)
        if grown == strip:
            break
        strip = grown
    return width // 2, body + strip, strip


def tile_grid(
    runs: Mapping[str, RunData],
    videos: Mapping[str, str | Path],
    out_path: str | Path,
    *,
    fps: float = 30,
    columns: int | None = None,
    gif: bool = False,
    progress: bool = True,
) -> Path:
    """Write the grid video of ``runs`` from their own videos, rendering nothing again.

    ``videos``: name -> the file :func:`render_run` wrote for that run at this ``fps`` (with its
    caption strip; all of one even size W x H). Each frame of each video is decoded once and
    halved by ffmpeg (the mean of each 2x2 block of pixels), its caption strip replaced by one sized to the cell
    (the run's name, time and |e|, as :func:`render_grid` captions a cell) and tiled. The cells
    are (W/2) x (:func:`tiled_cell_shape`) [px]: the arm at half the scale of the run's own
    video, the caption as legible as a rendered cell's. The time base runs from the earliest
    start to the latest end; a run that ended early holds its last frame ("ended" in its caption).
    """
    if not runs:
        raise ConfigError("runs: expected at least one run, got none")
    fps = _check_fps(fps)
    out = _check_out(out_path, gif)
    missing = [name for name in runs if name not in videos]
    if missing:
        raise ConfigError(f"videos: no video for {', '.join(map(repr, missing))}")
    rows, cols = grid_shape(len(runs), columns)
    t0 = min(float(r.t[0]) for r in runs.values())
    times = frame_times(t0, max(float(r.t[-1]) for r in runs.values()), fps)
    sources, gens = [], []
    try:
        size = None
        for name, run in runs.items():
            shape, gen, frames = _decoded_halves(Path(videos[name]))
            gens.append(gen)
            if size is not None and shape != size:
                raise RenderError(f"{videos[name]}: {shape[0]}x{shape[1]}, expected {size[0]}x{size[1]} as the other videos")
            size = shape
            own = frame_times(float(run.t[0]), float(run.t[-1]), fps)
            title = name if run.complete else f"{name} (incomplete)"
            sources.append([run, title, own, _shown_rows(run, own), frames, -1, None])
        if size[0] % 2 or size[1] % 2:
            raise RenderError(f"videos: {size[0]}x{size[1]}; tiling needs an even width and height")
        cell_w, cell_h, strip = tiled_cell_shape(size)
        top = caption_height(size[1]) // 2
        width, height = cols * cell_w, rows * cell_h
        if not gif:  # H.264: an even size, padded with background
            width, height = width + width % 2, height + height % 2
        canvas = np.full((height, width, 3), _GRID_BACKGROUND, np.uint8)
        cell = np.zeros((cell_h, cell_w, 3), np.uint8)
        with _AtomicVideo(out, (height, width), fps, gif) as sink, _progress(len(times), "grid", progress) as bar:
            for t in times:
                for i, source in enumerate(sources):
                    run, title, own, shown_rows, frames, index, body = source
                    want = int(np.clip(np.rint((t - own[0]) * fps), 0, len(own) - 1))
                    while index < want:  # a video shorter than its run's frames holds its last one
                        frame = next(frames, None)
                        if frame is None:
                            want = index
                            break
                        index, body = index + 1, frame[top:]
                    source[5], source[6] = index, body
                    cell[strip:] = body[:cell_h - strip]
                    r, c = divmod(i, cols)
                    lines = _caption_lines(run, title, int(shown_rows[max(index, 0)]), float(t))
                    canvas[r * cell_h:(r + 1) * cell_h, c * cell_w:(c + 1) * cell_w] = draw_caption(cell, lines)
                sink.add(canvas)
                bar.update(1)
    finally:
        for gen in gens:
            gen.close()
    return out


def _arm_of(run: RunData) -> PlantSource:
    """The run's plant: its planar ``arm`` parameters, or the MJCF file of its ``robot``."""
    arm = run.metadata.get("arm")
    robot = run.metadata.get("robot")
    where = run.path.with_suffix(".json") if run.path is not None else run.name
    if isinstance(arm, Mapping):
        return ArmParams.from_dict(arm, where=f"{where}: arm")
    if isinstance(robot, Mapping):
        mjcf = robot.get("mjcf")
        if not isinstance(mjcf, str) or not mjcf:
            raise ConfigError(f"{where}: robot.mjcf: expected the path of the plant's MJCF file, got {mjcf!r}")
        path = Path(mjcf)
        if not path.is_absolute() and not path.is_file() and run.path is not None:
            path = run.path.parent / path  # older runs recorded paths relative to where they ran
        if not path.is_file():
            raise ConfigError(f"{where}: robot.mjcf: no such file {mjcf!r}")
        return path.resolve()
    raise ConfigError(f"{where}: no 'arm' object (nor 'robot'); expected the plant's ArmParams.to_dict() or {{\"mjcf\": path}}")


def _even(v: int) -> int:
    return max(16, v - v % 2)


#: The renderers :func:`_render_task` keeps open, one per (plant, size), for the next video of
#: that plant in this process (a worker's, or the command's until :func:`_close_frames`).
_OPEN_FRAMES: dict[tuple, ArmFrames] = {}


def _open_frames(plant: PlantSource, size: tuple[int, int]) -> ArmFrames:
    key = (plant, tuple(size))
    if key not in _OPEN_FRAMES:
        _OPEN_FRAMES[key] = ArmFrames(plant, size).__enter__()
    return _OPEN_FRAMES[key]


def _close_frames() -> None:
    """Close the renderers :func:`_open_frames` kept."""
    while _OPEN_FRAMES:
        _OPEN_FRAMES.popitem()[1].__exit__(None, None, None)


def _render_task(kind: str, csv_paths: list[str], out: str, fps: float, size: tuple[int, int], extra,
                 gif: bool, progress: bool) -> str:
    """One unit of :func:`render_directory`'s work; runs in this or a child process. ``kind``:
    "run" (``extra``: the box to frame, or None), "tile" (``extra``: the runs' videos, written by
    earlier tasks: :func:`tile_grid`) or "grid" (cell by cell: :func:`render_grid`)."""
    runs = {Path(p).stem: load_run(p) for p in csv_paths}
    if kind == "tile":
        return str(tile_grid(runs, dict(zip(runs, extra)), out, fps=fps, gif=gif, progress=progress))
    check_renderer()
    if kind == "run":
        (run,) = runs.values()
        arm = _arm_of(run)
        return str(render_run(run, arm, out, fps=fps, size=size, gif=gif, progress=progress,
                              box=None if extra is None else tuple(extra), frames=_open_frames(arm, size)))
    arms = {name: _arm_of(run) for name, run in runs.items()}
    return str(render_grid(runs, arms, out, fps=fps, size_per_cell=size, gif=gif, progress=progress))


def render_directory(
    exp_dir: str | Path,
    *,
    controllers: Sequence[str] | None = None,
    fps: float = 30,
    size: tuple[int, int] = (640, 480),
    gif: bool = False,
    jobs: int = 1,
    grid: bool = True,
    progress: bool = True,
) -> list[Path]:
    """Render every run (or ``controllers``) of an experiment folder into ``exp_dir/videos/``.

    Writes ``<controller>.mp4`` per run at ``size`` and, with two or more runs and ``grid``,
    ``grid.mp4``: each frame is rendered once, for its run's video, and the grid tiles those
    frames halved (:func:`tile_grid`, once the runs' videos are written; cells half the width
    of ``size``, each under a caption strip sized to the cell), so 2-4 runs give a grid about
    ``size`` wide. A ``size`` whose halves are odd gets a grid rendered cell by cell
    (:func:`render_grid`, cells of about half the size). With a grid, every planar run on one arm
    is framed by the box all of them sweep, so the videos and the cells share one scale.
    ``.gif`` instead with ``gif=True``. Each run's plant comes from its JSON: ``arm``
    (planar-arm parameters) or ``robot.mjcf`` (an MJCF file). ``jobs`` > 1 renders files in that
    many spawned processes. Returns the files.

    Raises:
        ConfigError: unknown controller names (listing the available ones), bad options, a
            run without arm metadata, or a malformed run file.
        RenderError: no off-screen GL backend works (one line: what failed and the fix).
    """
    from jointlab.schema.core import Count, validate_value

    jobs = validate_value(Count, jobs, where="jobs")
    tasks = _video_tasks(Path(exp_dir), controllers=controllers, fps=fps, size=size, gif=gif, grid=grid)
    return _run_tasks(tasks, jobs=jobs, gif=gif, progress=progress)


def render_directories(exp_dirs: Sequence[str | Path], *, fps: float = 30, size: tuple[int, int] = (640, 480),
                       gif: bool = False, jobs: int = 1, progress: bool = True) -> list[Path]:
    """:func:`render_directory` for several experiment folders, all their videos in one pool of
    ``jobs`` processes (longest first), so no pool is started per folder."""
    from jointlab.schema.core import Count, validate_value

    jobs = validate_value(Count, jobs, where="jobs")
    tasks = [t for d in exp_dirs for t in _video_tasks(Path(d), controllers=None, fps=fps, size=size, gif=gif, grid=True)]
    return _run_tasks(tasks, jobs=jobs, gif=gif, progress=progress)


def _video_tasks(exp_dir: Path, *, controllers, fps, size, gif, grid) -> list[tuple]:
    """The render tasks of one experiment folder: (kind, run CSVs, output, fps, size, frames).

    Runs that cannot be drawn (no rows, no finite pose, a binary or malformed file, no plant in
    their JSON) are left out, one stderr line each; ConfigError if none is left."""
    from jointlab.viz.plots import report_skipped  # noqa: PLC0415

    runs, skipped = load_runs(exp_dir)
    if controllers is not None:
        if isinstance(controllers, str):
            controllers = [c.strip() for c in controllers.split(",") if c.strip()]
        names = set(runs) | {name for name, _ in skipped}
        unknown = [c for c in controllers if c not in names]
        if unknown:
            raise ConfigError(f"controllers: unknown {', '.join(map(repr, unknown))}; available: {', '.join(sorted(names))}")
        skipped = [(name, why) for name, why in skipped if name in controllers]
        runs = {name: runs[name] for name in dict.fromkeys(controllers) if name in runs}
    fps = _check_fps(fps)
    size = _check_size(size, gif=gif)
    if GRID_FILE in runs and grid and len(runs) > 1:
        raise ConfigError(f"controller name {GRID_FILE!r} collides with the grid video; pass grid=False")
    for name, run in list(runs.items()):
        try:
            _arm_of(run)
            if not np.isfinite(run.q).all(axis=1).any():
                raise ConfigError(f"run {name!r}: no row with finite joint positions to draw")
        except ConfigError as exc:
            skipped.append((name, str(exc)))
            del runs[name]
    if not runs:
        raise ConfigError(f"{exp_dir}: no run to render; {skipped[0][1]}")
    report_skipped(skipped, "videos")
    check_renderer()
    suffix = ".gif" if gif else ".mp4"
    out_dir = exp_dir / "videos"
    with_grid = grid and len(runs) > 1
    boxes = _shared_boxes(runs) if with_grid else {}
    tasks = [("run", [str(r.path)], str(out_dir / f"{name}{suffix}"), fps, size, boxes.get(name)) for name, r in runs.items()]
    if with_grid:
        _, cols = grid_shape(len(runs))
        scale = min(cols, 2)
        cell = (_even(size[0] // scale), _even(size[1] // scale))
        grid_out = str(out_dir / f"{GRID_FILE}{suffix}")
        if (2 * cell[0], 2 * cell[1]) == tuple(size):  # the runs' own frames, halved, are the cells
            tasks.append(("tile", [str(r.path) for r in runs.values()], grid_out, fps, size, [t[2] for t in tasks]))
        else:
            tasks.append(("grid", [str(r.path) for r in runs.values()], grid_out, fps, cell, None))
    weight = {str(r.path): r.duration for r in runs.values()}
    # rough cost for ordering: duration x cells (a tiled grid renders nothing)
    return [(task, 0.1 * sum(weight[p] for p in task[1]) if task[0] == "tile" else sum(weight[p] for p in task[1]))
            for task in tasks]


def _shared_boxes(runs: Mapping[str, RunData]) -> dict[str, tuple[float, float, float, float]]:
    """The box each planar run of a folder is framed by: the box every run on the same arm sweeps,
    so that its videos, and the grid's cells, show those runs at one scale."""
    arms: dict[ArmParams, list[str]] = {}
    for name, run in runs.items():
        arm = _arm_of(run)
        if isinstance(arm, ArmParams):
            arms.setdefault(arm, []).append(name)
    boxes = {}
    for arm, names in arms.items():
        frames = ArmFrames(arm, (64, 64))  # kinematics only: no renderer is opened
        box = tuple(float(v) for v in frames.motion_box(*(runs[n].q for n in names), *(runs[n].qd for n in names)))
        boxes.update({n: box for n in names})
    return boxes


def _run_tasks(weighted: list[tuple], *, jobs: int, gif: bool, progress: bool) -> list[Path]:
    tasks = [task for task, _ in weighted]
    if jobs == 1 or len(tasks) == 1:
        try:
            return [Path(_render_task(*task, gif, progress)) for task in tasks]
        finally:
            _close_frames()  # a worker's stay open until it exits: its next videos reuse them
    order = sorted(range(len(tasks)), key=lambda i: -weighted[i][1])  # longest first: better balance
    results: dict[int, Path] = {}
    folders = sorted({str(Path(task[2]).parent) for task in tasks})
    # An interrupt (SIGINT, SIGTERM) or a failed video stops the pool at once: queued videos are
    # cancelled, running ones terminated and their temporary files removed (worker_pool).
    # a tiled grid waits for the videos it is made of
    waiting = [i for i in order if tasks[i][0] == "tile"]
    with worker_pool(min(jobs, len(tasks)), cleanup=folders) as pool:
        running = {pool.submit(_render_task, *tasks[i], gif, False): i for i in order if i not in waiting}
        finished: set[str] = set()
        from tqdm import tqdm  # noqa: PLC0415

        with tqdm(total=len(tasks), desc="videos", unit="file", disable=not progress or not sys.stderr.isatty()) as bar:
            while running:
                done, _ = concurrent.futures.wait(running, return_when=concurrent.futures.FIRST_COMPLETED)
                for future in done:
                    i = running.pop(future)
                    results[i] = Path(future.result())
                    finished.add(tasks[i][2])
                    bar.update(1)
                for i in [i for i in waiting if all(src in finished for src in tasks[i][5])]:
                    waiting.remove(i)
                    running[pool.submit(_render_task, *tasks[i], gif, False)] = i
    return [results[i] for i in range(len(tasks))]


# Re-exported for callers that draw their own frames.
__all__ += ["ArmFrames", "FrameStyle", "draw_caption", "grid_shape", "render_directories"]

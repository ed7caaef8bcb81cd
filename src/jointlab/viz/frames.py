"""One video frame of the arm: the plant at q, a translucent ghost at q_d, a fading tip trail and
a caption strip. Used by :mod:`jointlab.viz.video`.

The ghost and the trail are extra geoms appended to the renderer's scene after
``update_scene`` (no second model): the ghost's pose comes from ``mj_kinematics`` of the same
model on a second ``MjData`` set to q_d, so ghost and arm coincide exactly when e = 0. For a
planar arm (:class:`ArmParams`) the ghost is one translucent capsule per link through the joint
points; for any other arm (an MJCF file, e.g. ``models/iiwa14.xml``) it is the arm's own moving
geoms at q_d (``mjv_addGeoms``), recoloured translucent and shrunk 10 % so that it hides inside
the arm at e = 0. The trail follows the site named ``tip`` (else the last body). The caption is drawn with Pillow on the RGB frame.
A planar arm's camera is placed to frame a box of its x-z plane tightly below the caption strip
(:meth:`ArmFrames.frame_box`): by default the disc of its reach, in videos the box its links and
their targets sweep during the run (:func:`motion_box`); an MJCF file's camera is its own.
The GL backend is picked when the first renderer is made (:func:`jointlab.viz.gl.renderer`).
"""

from __future__ import annotations

from jointlab.viz import gl as _gl

import functools
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from jointlab.errors import ConfigError, RenderError
from jointlab.arm.mjcf import LINK_RADIUS, arm_mjcf
from jointlab.arm.params import ArmParams

#: Ghost capsule radius as a multiple of the link radius: a thin translucent sleeve around the
#: arm when tracking is perfect, a separate arm when it is not.
GHOST_RADIUS_SCALE = 1.3
GHOST_RGBA = (0.25, 0.25, 0.30, 0.30)
#: A general arm's ghost geoms are its own, shrunk about their centres by this factor: a convex
#: geom scaled down lies inside itself, so at e = 0 the ghost hides inside the arm (no z-fighting,
#: no veil over the arm's colours) and shows only where q_d leaves the arm.
GHOST_GEOM_SCALE = 0.9
#: A general arm's ghost colour: bluish and denser than the planar sleeve, to show on a light floor.
GHOST_ARM_RGBA = (0.20, 0.35, 0.80, 0.45)
TRAIL_RGBA = (0.80, 0.10, 0.10, 0.85)
CAMERA = "front"

#: Scene flags turned off for speed: shadow maps triple the cost of a frame on a CPU renderer
#: (about 26 -> 12 ms at 640x480 with all three off); the generated scene's backdrop has no
#: reflectance and hides the skybox, so the last two change no pixel.
FAST_FLAGS_OFF = ("mjRND_SHADOW", "mjRND_REFLECTION", "mjRND_SKYBOX")

#: Room left around a planar arm's framed box, as a fraction of the box's larger side, plus the
#: ghost sleeve's radius [m] on every side.
FRAME_MARGIN = 0.06
#: The base block under a planar arm's first joint (x half-width, lowest z) [m], kept in frame.
_BASE_BOX = (0.12, -0.24)

#: A box of a planar arm's x-z plane [m]: (x_min, x_max, z_min, z_max).
Box = tuple[float, float, float, float]


def reach_box(reach: float) -> Box:
    """The disc of radius ``reach`` [m] about the first joint (and the base block under it)."""
    return (-reach, reach, min(-reach, _BASE_BOX[1]), reach)


def points_box(points: np.ndarray) -> Box:
    """The x-z bounding box of ``points`` (shape (K, 3)) [m] and the base block."""
    x, z = points[:, 0], points[:, 2]
    return (min(float(x.min()), -_BASE_BOX[0]), max(float(x.max()), _BASE_BOX[0]),
            min(float(z.min()), _BASE_BOX[1]), max(float(z.max()), 0.0))


@dataclass(frozen=True)
class FrameStyle:
    """What to draw besides the arm.

    Attributes:
        ghost: draw the target arm at q_d.
        trail_seconds: length of the tip trail [s]; 0 turns it off.
        caption: draw the caption strip.
        shadows: render shadow maps (about 2x slower on a CPU renderer).
    """

    ghost: bool = True
    trail_seconds: float = 1.5
    caption: bool = True
    shadows: bool = False


@functools.lru_cache(maxsize=8)
def _font(px: int) -> ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=px)
    except TypeError:  # Pillow without FreeType sizing
        return ImageFont.load_default()


#: Caption font size [px]: 1/11 of the frame's height, at least CAPTION_MIN_PX and at most
#: CAPTION_MAX_PX (a 240 px grid cell gets 21 px, where it had 9), then made smaller only as far
#: as the longest line needs to fit the frame's width: the labels of a grid video's cells stay readable.
CAPTION_MIN_PX = 9
CAPTION_MAX_PX = 22


def _caption_px(height: int) -> int:
    return min(CAPTION_MAX_PX, max(CAPTION_MIN_PX, height // 11))


def caption_height(height: int) -> int:
    """Height [px] of the two-line caption strip at the top of a frame ``height`` px tall."""
    return 2 * _caption_px(height) + 10


def draw_caption(frame: np.ndarray, lines: tuple[str, ...]) -> np.ndarray:
    """Frame with a dark strip at the top holding ``lines`` in white (returns a new array); the
    first line (the run's name) a little brighter and heavier than the second.

    Only the strip is drawn (Pillow on the strip's rows, not the whole frame), from a cached
    strip that already holds the first line: per frame, only the second line is drawn."""
    h, w = frame.shape[:2]
    px = _caption_px(h)
    strip = min(caption_height(h), h)
    shown = tuple(lines[:2])
    size = px
    measure = _MEASURE
    while size > CAPTION_MIN_PX - 2 and shown and max(measure.textlength(text, font=_font(size)) for text in shown) > w - 10:
        size -= 1
    image = _titled_strip(w, strip, px, size, shown[0] if shown else None).copy()
    if len(shown) > 1:
        ImageDraw.Draw(image).text((5, 3 + (px + 3)), shown[1], fill=(225, 225, 225), font=_font(size))
    out = frame.copy()
    out[:strip] = np.asarray(image)
    return out


#: Text measured without an image to draw on.
_MEASURE = ImageDraw.Draw(Image.new("RGB", (1, 1)))


@functools.lru_cache(maxsize=64)
def _titled_strip(width: int, strip: int, px: int, size: int, title: str | None) -> Image.Image:
    """The caption strip (``width`` x ``strip`` px, dark) with ``title`` drawn as its first line
    at font ``size`` [px] (line pitch from ``px``): copied and completed by :func:`draw_caption`."""
    image = Image.new("RGB", (width, strip), (20, 20, 24))
    if title is not None:
        ImageDraw.Draw(image).text((5, 3), title, fill=(255, 255, 255), font=_font(size),
                                   stroke_width=1 if size >= 12 else 0, stroke_fill=(20, 20, 24))
    return image


#: What a frame can draw: a planar arm by its parameters, or any arm by its MJCF file.
PlantSource = ArmParams | str | Path


def load_plant_model(plant: PlantSource) -> mujoco.MjModel:
    """The MuJoCo model of ``plant``: ``arm_mjcf(params)`` or the MJCF file (ConfigError if it fails)."""
    if isinstance(plant, ArmParams):
        return mujoco.MjModel.from_xml_string(arm_mjcf(plant))
    path = Path(plant)
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except (ValueError, OSError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise ConfigError(f"{path}: MuJoCo could not load the MJCF: {first}") from None


@functools.lru_cache(maxsize=16)
def _file_joint_count(path: str) -> int:
    return int(load_plant_model(Path(path)).nv)


def plant_joint_count(plant: PlantSource) -> int:
    """Number of joints of ``plant`` (a planar arm's n, or the MJCF's nv)."""
    if isinstance(plant, ArmParams):
        return plant.n
    return _file_joint_count(str(Path(plant).resolve()))


def _add_connector(scene: mujoco.MjvScene, kind: int, a: np.ndarray, b: np.ndarray, width: float, rgba) -> None:
    """Append a capsule (``width`` = radius [m]) or line (``width`` [px]) from ``a`` to ``b`` [m]."""
    if scene.ngeom >= scene.maxgeom:
        return  # scene full: drop decoration rather than fail
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, np.zeros(3), np.zeros(3), np.eye(3).ravel(), np.asarray(rgba, dtype=np.float32))
    mujoco.mjv_connector(geom, kind, width, a, b)
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    scene.ngeom += 1


class ArmFrames:
    """Renders frames of one arm; use as a context manager (it owns a GL context).

    Args:
        params: the plant: a planar arm (the model is ``arm_mjcf(params)``) or the path of an
            MJCF file (any arm; its camera ``front`` is used, else MuJoCo's free camera).
        size: (width, height) [px]; at most the MJCF's offwidth x offheight (1920 x 1080).
        style: what to draw besides the arm.
        box: for a planar arm, the x-z box [m] to frame (see :meth:`frame_box`); default the
            disc of its reach. Ignored for an MJCF file.
    """

    def __init__(self, params: PlantSource, size: tuple[int, int], style: FrameStyle = FrameStyle(),
                 box: Box | None = None):
        width, height = (int(size[0]), int(size[1]))
        if width < 16 or height < 16:
            raise RenderError(f"size {width}x{height} is too small; expected at least 16x16")
        self.planar = isinstance(params, ArmParams)
        self.model = load_plant_model(params)
        off_w, off_h = int(self.model.vis.global_.offwidth), int(self.model.vis.global_.offheight)
        if width > off_w or height > off_h:
            raise RenderError(f"size {width}x{height} exceeds the framebuffer {off_w}x{off_h} (offwidth x offheight in the MJCF's <visual><global>)")
        self.size = (width, height)
        self.style = style
        self.data = mujoco.MjData(self.model)
        self._ghost = mujoco.MjData(self.model)
        self.n = int(self.model.nv)
        if self.planar:
            self._bodies = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"link{j + 1}") for j in range(params.n)]
        else:
            self._bodies = [int(b) for b in self.model.jnt_bodyid]
        self._tip = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tip")
        self._camera = CAMERA if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA) >= 0 else -1
        self.reach = float(sum(params.lengths)) if self.planar else 0.0
        if self.planar:
            self.frame_box(box if box is not None else reach_box(self.reach))
        self._option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._renderer: mujoco.Renderer | None = None

    # --- lifetime -------------------------------------------------------------------------------
    def __enter__(self) -> "ArmFrames":
        width, height = self.size
        try:
            self._renderer = _gl.renderer(self.model, height=height, width=width)
        except Exception as exc:  # noqa: BLE001 - any GL failure becomes one RenderError line
            raise RenderError(gl_failure_message(exc)) from None
        return self

    def __exit__(self, *exc) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- kinematics -----------------------------------------------------------------------------
    def chain_points(self, q: np.ndarray) -> np.ndarray:
        """Joint positions p_1..p_n and the tip [m], shape (n + 1, 3), of the arm at ``q`` [rad]."""
        self._ghost.qpos[:] = q
        mujoco.mj_kinematics(self.model, self._ghost)
        tip = self._ghost.site_xpos[self._tip] if self._tip >= 0 else self._ghost.xpos[-1]
        return np.vstack([self._ghost.xpos[self._bodies], tip])

    def tip_positions(self, q: np.ndarray) -> np.ndarray:
        """Tip position [m] for each row of ``q`` (shape (N, n)), shape (N, 3): the site ``tip``,
        else the last body's origin."""
        out = np.empty((len(q), 3))
        for k, row in enumerate(q):
            self._ghost.qpos[:] = row
            mujoco.mj_kinematics(self.model, self._ghost)
            out[k] = self._ghost.site_xpos[self._tip] if self._tip >= 0 else self._ghost.xpos[-1]
        return out

    def motion_box(self, *qs: np.ndarray, step: int = 20) -> Box:
        """The x-z box [m] the joints and tip sweep over the finite rows of each ``q`` (shape
        (N, n), every ``step``-th row and the last), with the base block."""
        points = [np.zeros((1, 3))]
        for q in qs:
            q = np.asarray(q, dtype=float)
            rows = q[np.isfinite(q).all(axis=1)]
            for row in (np.vstack([rows[::step], rows[-1:]]) if len(rows) else rows):
                points.append(self.chain_points(row))
        return points_box(np.vstack(points))

    def frame_box(self, box: Box) -> None:
        """Move a planar arm's camera (on -y, looking along +y, its field of view unchanged) so
        that ``box`` = (x_min, x_max, z_min, z_max) [m] of the arm's plane, grown by
        :data:`FRAME_MARGIN` and the ghost's radius, fills the frame below the caption strip."""
        if not self.planar:
            return
        cam = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA)
        x0, x1, z0, z1 = (float(v) for v in box)
        floor = 0.05 * max(self.reach, 0.1)  # a box that is (almost) a point still shows the arm
        pad = FRAME_MARGIN * max(x1 - x0, z1 - z0, floor) + GHOST_RADIUS_SCALE * LINK_RADIUS
        x0, x1, z0, z1 = x0 - pad, x1 + pad, z0 - pad, z1 + pad
        width, height = self.size
        strip = caption_height(height) if self.style.caption else 0
        metres_per_px = max((x1 - x0) / width, (z1 - z0) / max(height - strip, 1))
        tan_half = np.tan(np.radians(float(self.model.cam_fovy[cam])) / 2)
        distance = metres_per_px * height / 2 / tan_half
        # the free rows below the strip are centred strip/2 px below the image centre
        self.model.cam_pos[cam] = ((x0 + x1) / 2, -distance, (z0 + z1) / 2 + metres_per_px * strip / 2)

    def _add_ghost_geoms(self, scene: mujoco.MjvScene, qd: np.ndarray) -> None:
        """The arm's moving geoms at ``qd`` [rad], translucent, appended to ``scene``."""
        self._ghost.qpos[:] = qd
        mujoco.mj_kinematics(self.model, self._ghost)
        first = scene.ngeom
        mujoco.mjv_addGeoms(self.model, self._ghost, self._option, self._perturb, int(mujoco.mjtCatBit.mjCAT_DYNAMIC), scene)
        for k in range(first, scene.ngeom):
            geom = scene.geoms[k]
            geom.rgba[:] = GHOST_ARM_RGBA
            geom.matid = -1
            geom.size[:] *= GHOST_GEOM_SCALE
            geom.category = mujoco.mjtCatBit.mjCAT_DECOR
            geom.segid = -1

    def _pose(self, q: np.ndarray) -> None:
        """Put the drawn arm at ``q`` [rad]: kinematics, then camera and light poses."""
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    # --- drawing --------------------------------------------------------------------------------
    def render(
        self,
        q: np.ndarray,
        qd: np.ndarray | None = None,
        *,
        trail: np.ndarray | None = None,
        caption: tuple[str, ...] = (),
    ) -> np.ndarray:
        """RGB frame (height, width, 3) uint8, a fresh array: arm at ``q`` [rad], ghost at ``qd``.

        ``trail``: tip positions [m], oldest first, shape (K, 3), drawn as a line that fades
        towards the past. ``caption``: up to two lines of text (drawn if the style says so).
        """
        if self._renderer is None:
            raise RenderError("ArmFrames.render called outside its 'with' block")
        self._pose(q)
        renderer = self._renderer
        renderer.update_scene(self.data, camera=self._camera)
        scene = renderer.scene
        self._set_flags(scene)
        if self.style.ghost and qd is not None and self.planar:
            points = self.chain_points(qd)
            for a, b in zip(points[:-1], points[1:]):
                _add_connector(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, a, b, GHOST_RADIUS_SCALE * LINK_RADIUS, GHOST_RGBA)
        elif self.style.ghost and qd is not None:
            self._add_ghost_geoms(scene, qd)
        if trail is not None and len(trail) > 1:
            # Lines, not capsules: a line costs ~0.03 ms to draw, a translucent capsule ~0.7 ms.
            count = len(trail) - 1
            px = max(1.0, round(self.size[1] / 160))
            for k in range(count):
                alpha = TRAIL_RGBA[3] * (k + 1) / count
                _add_connector(scene, mujoco.mjtGeom.mjGEOM_LINE, trail[k], trail[k + 1], px, (*TRAIL_RGBA[:3], alpha))
        frame = renderer.render().copy()
        if self.style.caption and caption:
            frame = draw_caption(frame, caption)
        return frame

    def _set_flags(self, scene: mujoco.MjvScene) -> None:
        for name in FAST_FLAGS_OFF:
            if name == "mjRND_SKYBOX" and not self.planar:
                continue  # a file's scene may have no backdrop: its skybox is the background
            if name != "mjRND_SHADOW" or not self.style.shadows:
                scene.flags[getattr(mujoco.mjtRndFlag, name)] = 0

    def segmentation(self, q: np.ndarray) -> np.ndarray:
        """(height, width) geom id per pixel (-1 for background) of the arm alone at ``q``."""
        if self._renderer is None:
            raise RenderError("ArmFrames.segmentation called outside its 'with' block")
        self._pose(q)
        renderer = self._renderer
        renderer.enable_segmentation_rendering()
        try:
            renderer.update_scene(self.data, camera=self._camera)
            self._set_flags(renderer.scene)
            seg = renderer.render().copy()
        finally:
            renderer.disable_segmentation_rendering()
        ids = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
        return ids

    def geom_ids(self, *names: str) -> list[int]:
        """Geom ids of ``names`` in the arm model."""
        return [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, name) for name in names]


def gl_failure_message(exc: BaseException) -> str:
    """One line saying why a MuJoCo renderer could not be made here, and what fixes it."""
    first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
    chosen = _gl.mujoco_import_backend() or ""
    if not chosen:  # jointlab picked the headless backend: say which other one works, if any
        platform = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
        tried = platform if platform in _gl.HEADLESS_BACKENDS else "egl"
        others = tuple(b for b in _gl.HEADLESS_BACKENDS if b != tried)
        try:
            working = _gl.probe_backend(others)
            return f"MuJoCo cannot open an off-screen OpenGL context ({first}); MUJOCO_GL={working} works here: set it and rerun"
        except RenderError:
            return f"MuJoCo cannot open an off-screen OpenGL context ({first}); {_gl.FIX_HINT}"
    others = tuple(b for b in _gl.HEADLESS_BACKENDS if b != chosen)
    try:
        working = _gl.probe_backend(others)
        return f"MuJoCo cannot render with MUJOCO_GL={chosen} ({first}); MUJOCO_GL={working} works here: set it and rerun"
    except RenderError:
        return f"MuJoCo cannot render with MUJOCO_GL={chosen} ({first}); {_gl.FIX_HINT}"

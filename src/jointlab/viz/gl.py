"""MuJoCo's off-screen OpenGL backend, picked when the first renderer is made.

Importing jointlab changes nothing in the caller's environment. MuJoCo reads ``MUJOCO_GL`` once,
when ``import mujoco`` runs, and without it would make GLFW contexts, which need a display. So
:func:`renderer` makes ``mujoco.Renderer`` objects with a context of the backend chosen here:

* ``MUJOCO_GL`` set (when mujoco was imported): that backend, as MuJoCo chose it — the user's word;
* unset: a headless backend, ``egl`` (or ``osmesa`` when ``PYOPENGL_PLATFORM`` says so), imported
  in this process on the first call; GLFW is never tried, a display or not.

Importing ``mujoco.egl`` / ``mujoco.osmesa`` sets ``PYOPENGL_PLATFORM`` if unset (MuJoCo's own
rule), so that happens only once something renders. :func:`ensure_gl_backend` is kept for a
process entry point that wants ``MUJOCO_GL`` in its environment (child processes inherit it).

:func:`probe_backend` finds a working backend by rendering a tiny model in a child process per
candidate (a process cannot switch backend once OpenGL is loaded); the result is cached.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
import threading
from typing import Any

from jointlab.errors import RenderError

#: Off-screen backends tried by :func:`probe_backend`, in order.
HEADLESS_BACKENDS = ("egl", "osmesa")

#: What to tell a user when no backend works.
FIX_HINT = "install libegl1 (EGL, e.g. Mesa's llvmpipe) or libosmesa6 (OSMesa), or set MUJOCO_GL to a backend that works here"

_PROBE_SCRIPT = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
with mujoco.Renderer(m, 24, 32) as r:
    r.update_scene(mujoco.MjData(m))
    img = r.render()
assert img.shape == (24, 32, 3)
print("ok")
"""

_LOCK = threading.Lock()


def ensure_gl_backend(default: str = "egl") -> str:
    """Set ``MUJOCO_GL`` to ``default`` if the user has not set it; return the backend in force.

    Only for a process's entry point that wants the choice in its environment (jointlab itself
    never calls it: :func:`renderer` picks the backend without touching the environment). Also sets
    ``PYOPENGL_PLATFORM`` for ``egl``/``osmesa`` when unset. If mujoco is already imported the
    environment is left alone and the backend mujoco chose at import is returned.
    """
    if "mujoco" in sys.modules:
        return mujoco_import_backend()
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not backend:
        backend = default
        os.environ["MUJOCO_GL"] = backend
    if backend in HEADLESS_BACKENDS:
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


#: MUJOCO_GL values with which MuJoCo defines no GLContext at all.
_DISABLED = ("disable", "disabled", "off", "false", "0")

#: For each module MuJoCo's GLContext can come from, the MUJOCO_GL values that lead MuJoCo to it
#: (mujoco.rendering.classic.gl_context), and what to answer when the environment now says
#: something else: the class alone cannot tell GLFW chosen by default ("") from ``glfw``,
#: ``glx``, ``enable``, ... nor, on macOS, CGL by default from ``cgl``.
_CHOSEN_BY = {
    "mujoco.egl": (("egl",), "egl"),
    "mujoco.osmesa": (("osmesa",), "osmesa"),
    "mujoco.glfw": (("", "glfw", "glx", "wgl", "enable", "enabled", "on", "true", "1"), ""),
    "mujoco.cgl": (("", "cgl", "enable", "enabled", "on", "true", "1"), ""),
}


def mujoco_import_backend() -> str:
    """The ``MUJOCO_GL`` value mujoco saw when it was imported ("" for unset, None if not imported).

    Told by public information only: the class MuJoCo chose at import,
    ``mujoco.rendering.classic.gl_context.GLContext`` (its ``__module__``: ``mujoco.egl``,
    ``mujoco.osmesa``, ``mujoco.glfw``, ``mujoco.cgl``), read under this module's lock (which
    :func:`renderer` holds while it swaps that class for a moment), and ``os.environ["MUJOCO_GL"]``
    where the class alone cannot tell (GLFW is MuJoCo's default for an unset ``MUJOCO_GL`` as well
    as the explicit ``glfw``). An environment changed since the import, to a value that would not
    have led MuJoCo to that class, is answered with MuJoCo's default choice ("" for GLFW or CGL,
    the backend's name for EGL and OSMesa).
    """
    if "mujoco" not in sys.modules:
        return None  # type: ignore[return-value]
    now = os.environ.get("MUJOCO_GL", "").strip().lower()
    try:
        from mujoco.rendering.classic import gl_context  # noqa: PLC0415
    except ImportError:  # older layouts
        return now
    with _LOCK:
        chosen = getattr(gl_context, "GLContext", None)
    if chosen is None:  # MuJoCo rendering disabled at import
        return now if now in _DISABLED else "disabled"
    module = getattr(chosen, "__module__", "") or ""
    if module not in _CHOSEN_BY:  # a placeholder for a backend that failed to load, or a layout unknown here
        return now
    values, default = _CHOSEN_BY[module]
    return now if now in values else default


@functools.lru_cache(maxsize=1)
def _headless_context() -> tuple[str, Any]:
    """(backend, GLContext class) for a process whose mujoco was imported without ``MUJOCO_GL``."""
    platform = os.environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    backend = platform if platform in HEADLESS_BACKENDS else "egl"
    try:
        if backend == "egl":
            from mujoco.egl import GLContext  # noqa: PLC0415
        else:
            from mujoco.osmesa import GLContext  # noqa: PLC0415
    except Exception as exc:  # noqa: BLE001 - a missing library is an ImportError, OSError or AttributeError
        raise RuntimeError(f"MUJOCO_GL unset, {backend} could not be loaded: {str(exc).strip() or type(exc).__name__}") from None
    return backend, GLContext


def active_backend() -> str:
    """The backend :func:`renderer` uses in this process: the user's ``MUJOCO_GL`` or the headless
    one picked for them ("egl"/"osmesa"); it loads that backend on first use."""
    import mujoco  # noqa: F401, PLC0415

    chosen = mujoco_import_backend() or ""
    if chosen:
        return chosen
    return _headless_context()[0]


def renderer(model: Any, *, height: int, width: int) -> Any:
    """A ``mujoco.Renderer`` of ``height`` x ``width`` [px] on the backend picked for this process.

    Parameters
    ----------
    model : mujoco.MjModel
        The model to render.
    height, width : int
        Image size [px], at most the model's off-screen framebuffer.

    Returns
    -------
    mujoco.Renderer
        Use it as a context manager (it owns a GL context).

    Raises
    ------
    Exception
        Whatever MuJoCo or the GL library raise; callers turn it into a one-line
        :class:`~jointlab.errors.RenderError` (:func:`jointlab.viz.frames.gl_failure_message`).

    Examples
    --------
    >>> import mujoco
    >>> m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
    >>> with renderer(m, height=24, width=32) as r:
    ...     r.update_scene(mujoco.MjData(m))
    ...     r.render().shape
    (24, 32, 3)
    """
    import mujoco  # noqa: PLC0415

    if mujoco_import_backend():  # the user set MUJOCO_GL: MuJoCo's own choice
        return mujoco.Renderer(model, height=height, width=width)
    _, context = _headless_context()
    from mujoco.rendering.classic import gl_context  # noqa: PLC0415

    with _LOCK:  # Renderer reads gl_context.GLContext once, while it is built
        saved = getattr(gl_context, "GLContext", None)
        gl_context.GLContext = context
        try:
            return mujoco.Renderer(model, height=height, width=width)
        finally:
            gl_context.GLContext = saved


def _try_backend(backend: str, timeout: float) -> str | None:
    """None if ``backend`` renders in a child process, else a one-line reason."""
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE_SCRIPT], env=env, capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return f"timed out after {timeout:g} s"
    except OSError as exc:
        return f"could not start Python: {exc}"
    if proc.returncode == 0 and "ok" in proc.stdout:
        return None
    lines = [ln.strip() for ln in proc.stderr.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit code {proc.returncode}"


@functools.lru_cache(maxsize=None)
def _probe(candidates: tuple[str, ...], timeout: float) -> tuple[str | None, tuple[tuple[str, str], ...]]:
    failures = []
    for backend in candidates:
        reason = _try_backend(backend, timeout)
        if reason is None:
            return backend, tuple(failures)
        failures.append((backend, reason))
    return None, tuple(failures)


def probe_backend(candidates: tuple[str, ...] | None = None, *, timeout: float = 30.0) -> str:
    """Name of the first off-screen backend that renders here (cached per candidate list).

    Candidates default to the user's ``MUJOCO_GL`` (if set) then ``egl``, ``osmesa``. Each is
    tried in a child Python process (about 0.3 s each). Raises :class:`RenderError` with one line
    (what failed, and the fix) when none works.
    """
    if candidates is None:
        user = os.environ.get("MUJOCO_GL", "").strip().lower()
        candidates = tuple(dict.fromkeys(([user] if user else []) + list(HEADLESS_BACKENDS)))
    found, failures = _probe(tuple(candidates), float(timeout))
    if found is not None:
        return found
    tried = "; ".join(f"MUJOCO_GL={b}: {why}" for b, why in failures)
    raise RenderError(f"no off-screen OpenGL backend works ({tried}); {FIX_HINT}")

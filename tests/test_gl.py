"""gl.mujoco_import_backend: the MUJOCO_GL value MuJoCo saw at import, told from public information
(the GLContext class MuJoCo chose, and the environment), each case in a fresh process."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

_SCRIPT = r"""
import os, sys
from jointlab.viz import gl
before = gl.mujoco_import_backend()
import mujoco
from mujoco.rendering.classic import gl_context
print(repr(before), repr(gl.mujoco_import_backend()), gl_context.GLContext.__module__)
if len(sys.argv) > 1:  # the environment changed after the import
    os.environ["MUJOCO_GL"] = sys.argv[1]
    print(repr(gl.mujoco_import_backend()))
"""


def _run(value: str | None, *later: str) -> list[str]:
    env = dict(os.environ)
    env.pop("MUJOCO_GL", None)
    env.pop("PYOPENGL_PLATFORM", None)
    if value is not None:
        env["MUJOCO_GL"] = value
    proc = subprocess.run([sys.executable, "-c", _SCRIPT, *later], env=env, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0 and "mujoco" in proc.stderr and value not in (None, "egl"):
        pytest.skip(f"MUJOCO_GL={value} does not import here: {proc.stderr.strip().splitlines()[-1]}")
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.split()


@pytest.mark.parametrize(
    ("value", "expected", "module"),
    [
        (None, "", "mujoco.glfw"),  # MuJoCo's default class, and jointlab's cue to pick a headless backend
        ("egl", "egl", "mujoco.egl"),
        ("osmesa", "osmesa", "mujoco.osmesa"),
        ("glfw", "glfw", "mujoco.glfw"),
        (" EGL ", "egl", "mujoco.egl"),  # MuJoCo strips and lowers the value
    ],
)
def test_backend_as_mujoco_saw_it(value, expected, module):
    before, after, chosen = _run(value)
    assert before == "None"  # mujoco not imported yet
    assert chosen == module
    assert after == repr(expected)


@pytest.mark.parametrize(
    ("value", "later", "expected"),
    [
        (None, "egl", ""),  # set after the import: MuJoCo chose GLFW by default, jointlab renders headless
        ("egl", "glfw", "egl"),  # the class says EGL whatever the environment says now
        ("glfw", "", ""),  # removed after the import: GLFW is also MuJoCo's default
    ],
)
def test_environment_changed_after_import(value, later, expected):
    *_, answer = _run(value, later)
    assert answer == repr(expected)


def test_swapped_class_is_not_read_while_renderer_builds():
    """renderer() swaps gl_context.GLContext under gl's lock: a reader waits for the lock, so it
    never sees the headless class in place of MuJoCo's own choice."""
    script = r"""
import threading, time
import mujoco
from mujoco.rendering.classic import gl_context
from jointlab.viz import gl
import mujoco.egl
seen = []
with gl._LOCK:
    saved = gl_context.GLContext
    gl_context.GLContext = mujoco.egl.GLContext
    reader = threading.Thread(target=lambda: seen.append(gl.mujoco_import_backend()))
    reader.start()
    time.sleep(0.3)
    waiting = reader.is_alive()
    gl_context.GLContext = saved
reader.join(10)
print(waiting, repr(seen[0]))
"""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["True", "''"]

"""The rows of a single run, compiled: read the state, the law's kernel, log, actuate, step.

When a run is one simulation on the ideal plant and its controller's law is a compiled kernel
alone (:meth:`jointlab.control.base.Controller.compiled`), the loop hands whole blocks of rows to
:func:`run_rows`, which does per row what :func:`jointlab.sim.loop.run_closed_loop` does in Python
(the same steps in the same order, with the same kernel), calling MuJoCo's ``mj_step`` from
compiled code. The blocks are checked by the loop as any others.

The kernel and ``mj_step`` are passed as first-class functions (Numba's function types, their
addresses given at run time), so :func:`run_rows` is compiled once per kernel signature and cached
on disk, not once per process. ``mj_step`` is the one of the ``libmujoco`` that the ``mujoco``
package loaded; when it cannot be found (another platform's file name), runs take the Python path.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path
from typing import Any, Callable

import numba
import numba.extending
import numpy as np
from numba import types
from numba.core.types.function_type import CompileResultWAP, WrapperAddressProtocol


@functools.cache
def _mujoco_library() -> ctypes.CDLL | None:
    import mujoco

    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco*.dll"):
        for path in sorted(folder.glob(pattern)):
            try:
                return ctypes.CDLL(str(path))
            except OSError:  # pragma: no cover - a file of another platform
                continue
    return None  # pragma: no cover


class _MjStep(WrapperAddressProtocol):
    """MuJoCo's ``void mj_step(const mjModel*, mjData*)`` as a first-class function of two
    addresses (``MjModel._address``, ``MjData._address``)."""

    def __init__(self, lib: ctypes.CDLL):
        self.address = ctypes.cast(lib.mj_step, ctypes.c_void_p).value

    def __wrapper_address__(self) -> int:
        return self.address

    def signature(self):
        return types.void(types.int64, types.int64)


@functools.cache
def mj_step_function() -> _MjStep | None:
    """``mj_step`` for :func:`run_rows`, or None where the library is not found."""
    lib = _mujoco_library()
    return _MjStep(lib) if lib is not None else None


def kernel_function(kernel: Callable, k: int, x: np.ndarray, out: np.ndarray, args: tuple) -> Any:
    """The compiled ``kernel(k, x, out, *args)`` for these argument types, as a first-class
    function (compiled now if it was not yet, from Numba's cache when it can)."""
    sig = tuple(numba.typeof(a) for a in (k, x, out, *args))
    if sig not in kernel.overloads:
        kernel.compile(sig)
    return CompileResultWAP(kernel.overloads[sig])


@numba.njit(cache=True, error_model="numpy", boundscheck=False)
def run_rows(law, args, step, model_address, data_address, qpos, qvel, ctrl, warnings, xu, x, u, XUb, start, stop,
             steps, substeps, block, max_speed, max_control):
    """Rows [start, stop) of one simulation on the ideal plant, in blocks of ``block`` rows from
    ``start``; returns the rows done: all of them, or up to the end of the first block that holds a
    bad row or in which MuJoCo warned (the loop then checks that block as it checks any).

    Per row k: (q, q̇) from MuJoCo's qpos, qvel into the row buffer ``xu`` (1, width); the law
    ``law(k, x, u, *args)`` on its views; the row logged into ``XUb[k − start]``; the torque
    (columns 2n..3n of the row, the torque the plant receives) into ``ctrl``; then ``substeps``
    MuJoCo steps unless k is the last row (``steps``). A bad row: a state not finite or faster than
    ``max_speed`` [rad/s], a torque not finite or beyond ``max_control`` [N·m]. ``warnings`` is
    MuJoCo's live count of each warning (``MjData.warning.number``).
    """
    n = ctrl.shape[0]
    width = xu.shape[1]
    seen = warnings.copy()
    bad = False
    for k in range(start, stop):
        for i in range(n):
            xu[0, i] = qpos[i]
            xu[0, n + i] = qvel[i]
        law(k, x, u, *args)
        j = k - start
        for c in range(width):
            XUb[j, 0, c] = xu[0, c]
        for i in range(n):
            v, w = xu[0, n + i], xu[0, 2 * n + i]
            if not (abs(v) <= max_speed and abs(w) <= max_control and abs(xu[0, i]) < np.inf):
                bad = True  # NaN fails every comparison
            ctrl[i] = w
        if k < steps:
            for _ in range(substeps):
                step(model_address, data_address)
        if (j + 1) % block == 0 or k == stop - 1:
            for i in range(warnings.shape[0]):
                if warnings[i] != seen[i]:
                    bad = True
            if bad:
                return j + 1
    return stop - start


@numba.extending.intrinsic
def _call_address(typingctx, address, model_address, data_address):
    """Call the C function ``void f(void*, void*)`` at ``address`` (an int) with two addresses."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        from llvmlite import ir

        fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(64), ir.IntType(64)])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fn, [args[1], args[2]])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True, boundscheck=False)
def finish_row(xu, XUb, j, ctrl, qpos, qvel, ints, step):
    """The end of a row of a single run on the ideal plant, after its law (run from Python): log
    the row buffer ``xu`` into ``XUb[j]``, the torque (columns 2n..3n) into ``ctrl``, then, when
    ``step``, the period's MuJoCo steps and the next row's (q, q̇) into ``xu``.

    ``ints`` holds (n, substeps, address of mj_step, MjModel address, MjData address).
    """
    n, substeps = ints[0], ints[1]
    width = xu.shape[1]
    for c in range(width):
        XUb[j, 0, c] = xu[0, c]
    for i in range(n):
        ctrl[i] = xu[0, 2 * n + i]
    if step:
        for _ in range(substeps):
            _call_address(ints[2], ints[3], ints[4])
        for i in range(n):
            xu[0, i] = qpos[i]
            xu[0, n + i] = qvel[i]


def row_finisher(mj_model, mj_data, xu: np.ndarray, XUb: np.ndarray, substeps: int) -> Callable | None:
    """:func:`finish_row` bound to this run's arrays' types (its entry point: no dispatch per
    call) and the ``ints`` it reads, as ``(f, ints)``; None where MuJoCo's library is not found."""
    step = mj_step_function()
    if step is None:  # pragma: no cover
        return None
    n = mj_data.ctrl.shape[0]
    ints = np.array([n, substeps, step.address, mj_model._address, mj_data._address], dtype=np.int64)
    args = (xu, XUb, 0, mj_data.ctrl, mj_data.qpos, mj_data.qvel, ints, True)
    sig = tuple(numba.typeof(a) for a in args)
    sig = tuple(t.copy(layout="A") if isinstance(t, types.Array) else t for t in sig)
    if sig not in finish_row.overloads:
        finish_row.compile(sig)
    return finish_row.overloads[sig].entry_point, ints

"""A user's code that fails: one summary line naming the controller, its module and the exception,
then the user's own frames (none of jointlab's, nor the standard library's).

User code is what a file names as ``module:Class`` or an entry point: its import, its gains'
checks, its constructor, its ``setup()`` and its law. jointlab runs it in the same process with
the user's rights (it can read and write anything the user can: that is what running code means).
Whatever it raises, ``SystemExit`` included, becomes a :class:`UserCodeError`; ``KeyboardInterrupt``
stays an interruption (exit 130), never a success.

Exit codes: 2 when the user's code fails before any output exists (import, gains, constructor,
``setup()`` or the law's first period, which :func:`jointlab.experiments.runner.prepare` tries
first); 1 when the law fails later in a run, after files were written (a crash, not an input
error: the files of the runs before are kept whole and the folder is marked incomplete).
"""

from __future__ import annotations

import sys
import sysconfig
import traceback
from pathlib import Path
from types import TracebackType
from typing import Iterable

from jointlab.errors import ConfigError, one_line

#: What a user's code may raise that jointlab reports as its failure (never an exit 0).
USER_ERRORS = (Exception, SystemExit)

_JOINTLAB_DIR = Path(__file__).resolve().parent
_LIBRARY_DIRS = tuple(
    Path(p).resolve() for p in {sysconfig.get_paths().get(k) for k in ("stdlib", "platstdlib", "purelib", "platlib")} if p
)


class UserCodeError(ConfigError):
    """A user's controller code failed. ``str()`` is the one-line summary; :attr:`frames` the
    user's own frames (formatted, possibly empty); :attr:`exit_code` 2 before any output, 1 after."""

    def __init__(self, summary: str, *, frames: str = "", exit_code: int = 2):
        super().__init__(summary)
        self.frames = frames
        self.exit_code = exit_code



def is_user_class(cls: type) -> bool:
    """True for a class defined outside jointlab (a user's controller, or a subclass of a shipped one)."""
    return not (cls.__module__ == "jointlab" or cls.__module__.startswith("jointlab."))


def module_roots(module_name: str) -> list[Path]:
    """Files and folders that hold the user's module ``module_name`` (its top-level package)."""
    roots = []
    for name in {module_name, module_name.partition(".")[0]}:
        mod = sys.modules.get(name)
        origin = getattr(mod, "__file__", None)
        if origin:
            path = Path(origin).resolve()
            roots.append(path.parent if path.name == "__init__.py" else path)
    return roots


def _inside(path: Path, roots: Iterable[Path]) -> bool:
    return any(path == r or r in path.parents for r in roots)


def user_frames(tb: TracebackType | None, roots: Iterable[Path] = ()) -> str:
    """The frames of ``tb`` in the user's code, formatted as Python does (``File ..., line ..., in ...``).

    With ``roots`` (the user's module files or folders), the frames inside them; otherwise every
    frame outside jointlab, the standard library and installed packages."""
    roots = [Path(r).resolve() for r in roots]
    kept = []
    for frame in traceback.extract_tb(tb):
        if frame.filename.startswith("<"):  # importlib's frozen bootstrap, exec'd strings
            continue
        path = Path(frame.filename).resolve()
        if roots:
            if _inside(path, roots):
                kept.append(frame)
        elif not (_inside(path, [_JOINTLAB_DIR]) or _inside(path, _LIBRARY_DIRS)):
            kept.append(frame)
    return "".join(traceback.format_list(kept))


def describe_exception(exc: BaseException) -> str:
    """``TypeError: message`` (``SystemExit(3)`` for an exit, whose message is its code)."""
    if isinstance(exc, SystemExit):
        return f"SystemExit({exc.code!r}) (the code called sys.exit or raised SystemExit)"
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def user_code_error(exc: BaseException, *, where: str, what: str, roots: Iterable[Path] = (), exit_code: int = 2,
                    verb: str = "failed") -> UserCodeError:
    """A :class:`UserCodeError` for ``exc``, raised by ``what`` (e.g. "the law of controller 'x'
    (my_laws:Law, module my_laws)") at key path ``where``: ``WHERE: WHAT failed: TypeError: ...``."""
    summary = f"{where}: {what} {verb}: {describe_exception(exc)}"
    return UserCodeError(summary, frames=user_frames(exc.__traceback__, roots), exit_code=exit_code)


def user_code_cause(exc: BaseException | None) -> UserCodeError | None:
    """The :class:`UserCodeError` ``exc`` is or was raised while handling (a caller that re-raised it
    as a plain ConfigError with a prefix keeps it as ``__context__``), if any."""
    seen = 0
    while exc is not None and seen < 20:
        if isinstance(exc, UserCodeError):
            return exc
        exc = exc.__cause__ or exc.__context__
        seen += 1
    return None


def from_user_code(exc: BaseException, cls: type, *, where: str, label: str, exit_code: int = 2) -> UserCodeError | None:
    """A :class:`UserCodeError` if ``exc`` (raised while running a controller of class ``cls``) came
    from the user's code: ``cls`` is a user's class and a frame of the traceback lies in its module
    (or it is a ``SystemExit``); None otherwise (an error of jointlab's, to be raised as it is)."""
    if not is_user_class(cls) or isinstance(exc, ConfigError):
        return None
    roots = module_roots(cls.__module__)
    frames = user_frames(exc.__traceback__, roots)
    if not frames and not isinstance(exc, SystemExit):
        return None
    return UserCodeError(f"{where}: {controller_label(label, cls)} failed: {describe_exception(exc)}", frames=frames,
                         exit_code=exit_code)


def controller_label(label: str, cls: type) -> str:
    """``controller 'LABEL' (module:Class, module MODULE)`` for messages."""
    return f"controller {label!r} ({cls.__module__}:{cls.__qualname__}, module {cls.__module__})"

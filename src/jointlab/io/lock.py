"""One writer per folder: a command that writes into a folder holds its lock until it ends.

The lock is a :class:`filelock.FileLock` (an exclusive ``flock`` on POSIX, ``msvcrt`` locking on
Windows, a marker file where neither exists) on a small file beside the folder,
``PARENT/.NAME.jointlab-lock`` (inside the folder, ``DIR/.jointlab-lock``, only when the parent is
not writable), holding the holder's pid and command. A second command that wants the folder is
refused at once with one line naming the holder; it never waits. The kernel drops the lock itself
if the holder dies (a file a killed holder leaves is taken over), so a native lock is never stale.
Outside the folder, the lock file cannot make a fresh folder look non-empty.

Safety of the lock file itself:

* it is opened without following links (filelock >= 3.20.1 opens with ``O_NOFOLLOW``, and creates
  with ``O_CREAT | O_EXCL``): a symbolic link planted at the lock path is refused, never written
  through; a hard link (a second name of someone's file) is refused before anything is written;
* a folder name so long that the lock's name would pass the file system's name limit gets a
  shortened name ending in a digest of the full one;
* a folder inside a folder another command holds is refused while that ancestor is held (the
  command's own nested locks, such as ``run``'s ``--out`` and ``--out/<experiment>``, are allowed).

Worker processes of the holder (figures, videos) stop publishing and exit when the holder dies
(:func:`jointlab.io.outputs.publish`, :mod:`jointlab.viz.workers`), so the lock covers the holder's
whole family of processes.
"""

from __future__ import annotations

import errno
import hashlib
import os
import stat
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from jointlab.errors import ConfigError

#: Suffix of a lock file beside its folder; ``LOCK_IN_FOLDER`` is the name used inside it.
LOCK_SUFFIX = ".jointlab-lock"
LOCK_IN_FOLDER = ".jointlab-lock"

#: The longest file name [bytes] assumed where the file system does not say (POSIX NAME_MAX).
NAME_MAX = 255

#: Folders this process holds (resolved path -> lock), so its own nested locks are allowed.
_HELD: dict[Path, "FolderLock"] = {}


def _filelock():
    """The filelock module, imported quietly (where ``fcntl`` is missing it warns that only its soft
    lock is available: that lock is what jointlab then uses, so the warning says nothing new)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import filelock
    return filelock


@dataclass
class FolderLock:
    """A held lock on ``folder`` (lock file ``path``). Release with :meth:`release` or use as a
    context manager."""

    folder: Path
    path: Path
    lock: Any = field(repr=False)
    inode: tuple[int, int] | None = None  # (st_dev, st_ino) of the file locked (native locks)

    def release(self) -> None:
        """Remove the lock file (if it is still the one locked) and drop the lock (idempotent)."""
        if self.lock is None:
            return
        try:
            if self.inode is not None:
                st = os.lstat(self.path)
                if (st.st_dev, st.st_ino) == self.inode:
                    os.unlink(self.path)  # while held: a later taker creates a fresh file
        except OSError:
            pass
        try:
            self.lock.release(force=True)
        finally:
            self.lock = None
            for key in [k for k, v in _HELD.items() if v is self]:
                del _HELD[key]

    @property
    def held(self) -> bool:
        return self.lock is not None

    def __enter__(self) -> "FolderLock":
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _name_max(folder: Path) -> int:
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (OSError, ValueError, AttributeError):
        return NAME_MAX


def lock_path(folder: str | Path) -> Path:
    """Where the lock of ``folder`` lives: beside it, ``PARENT/.NAME.jointlab-lock``; for a name too
    long for that, ``PARENT/.NAME-START~DIGEST.jointlab-lock`` (16 hex digits of NAME's SHA-256)."""
    folder = Path(folder).resolve()
    if folder.parent == folder:  # the file system's root: inside it
        return folder / LOCK_IN_FOLDER
    name = f".{folder.name}{LOCK_SUFFIX}"
    limit = _name_max(folder.parent) if folder.parent.is_dir() else NAME_MAX
    if len(os.fsencode(name)) > limit:
        digest = hashlib.sha256(os.fsencode(folder.name)).hexdigest()[:16]
        room = limit - len(f".~{digest}{LOCK_SUFFIX}".encode())
        start = os.fsencode(folder.name)[:max(room, 0)].decode("utf-8", "ignore")
        name = f".{start}~{digest}{LOCK_SUFFIX}"
    return folder.parent / name


def lock_folder(folder: str | Path, command: str, *, flag: str = "--out") -> FolderLock:
    """Take the lock of ``folder`` for ``command`` (e.g. "run"); ConfigError naming ``flag`` and the
    holder if another command holds it or one of its ancestors. The folder need not exist (its
    parent must, or is made)."""
    folder = Path(folder)
    check_ancestors(folder, flag)
    path = lock_path(folder)
    try:
        held = _take(path, folder, command, flag)
    except OSError as exc:
        if exc.errno not in (errno.EACCES, errno.EPERM, errno.EROFS) or not folder.is_dir():
            raise ConfigError(f"{flag}: cannot lock {str(folder)!r}: {exc.strerror or exc}") from None
        try:  # the parent is read-only: the lock lives inside the folder
            held = _take(folder / LOCK_IN_FOLDER, folder, command, flag)
        except OSError as exc2:
            raise ConfigError(f"{flag}: cannot lock {str(folder)!r}: {exc2.strerror or exc2}") from None
    _HELD[folder.resolve()] = held
    return held


def check_ancestors(folder: str | Path, flag: str = "--out") -> None:
    """ConfigError if a folder above ``folder`` is held by another command (not this process); a
    command calls it before it creates ``folder``, so nothing appears inside a held folder."""
    folder = Path(folder)
    resolved = folder.resolve()
    for ancestor in resolved.parents:
        if ancestor in _HELD:
            continue
        for candidate in {lock_path(ancestor), ancestor / LOCK_IN_FOLDER}:
            holder = _held_by_other(candidate)
            if holder is not None:
                raise ConfigError(
                    f"{flag}: {str(folder)!r} is inside {str(ancestor)!r}, which is being written by another jointlab "
                    f"command ({holder}); wait for it to finish or choose a folder outside it"
                )


def _held_by_other(path: Path) -> str | None:
    """The holder of the lock file ``path`` if another process holds it; None if nobody does (or it
    is no lock file: missing, a link, not a regular file)."""
    try:
        if not stat.S_ISREG(os.lstat(path).st_mode):
            return None
    except OSError:
        return None
    filelock = _filelock()
    probe = filelock.FileLock(str(path), timeout=0, is_singleton=False)
    try:
        probe.acquire()
    except filelock.Timeout:
        return _holder(path)
    except OSError:
        return None
    probe.release(force=True)
    return None


def _take(path: Path, folder: Path, command: str, flag: str) -> FolderLock:
    filelock = _filelock()
    path.parent.mkdir(parents=True, exist_ok=True)
    native = not issubclass(filelock.FileLock, filelock.SoftFileLock)
    for _ in range(100):
        seen: dict[str, Any] = {}

        def on_acquired(fd: int) -> None:
            st = os.fstat(fd)
            seen["stat"] = st
            if stat.S_ISREG(st.st_mode) and st.st_nlink == 1:  # never write into a second name of a file
                os.ftruncate(fd, 0)
                os.write(fd, f"pid {os.getpid()}: jointlab {command}\n".encode())

        options: dict[str, Any] = {"on_acquired": on_acquired} if native else {}
        lock = filelock.FileLock(str(path), timeout=0, is_singleton=False, **options)
        try:
            lock.acquire()
        except filelock.Timeout:
            raise ConfigError(
                f"{flag}: {str(folder)!r} is being written by another jointlab command ({_holder(path)}); "
                "wait for it to finish or choose another folder"
            ) from None
        except OSError as exc:
            if exc.errno == errno.ELOOP or path.is_symlink():
                raise ConfigError(
                    f"{flag}: cannot lock {str(folder)!r}: its lock file {str(path)!r} is a symbolic link, which "
                    "jointlab does not follow (remove it)"
                ) from None
            raise
        if not native:
            return FolderLock(folder=folder, path=path, lock=lock)
        st = seen["stat"]
        if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
            lock.release(force=True)
            raise ConfigError(
                f"{flag}: cannot lock {str(folder)!r}: its lock file {str(path)!r} is not a plain file of its own "
                f"({st.st_nlink} names), which jointlab does not write into (remove it)"
            )
        try:  # the holder before us may have removed the file we opened: lock the one at the path
            now = os.lstat(path)
            same = (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino)
        except FileNotFoundError:
            same = False
        if not same:
            lock.release(force=True)
            continue
        return FolderLock(folder=folder, path=path, lock=lock, inode=(st.st_dev, st.st_ino))
    raise ConfigError(f"{flag}: cannot lock {str(folder)!r}: its lock file keeps changing")


def _holder(path: Path) -> str:
    """The first line of the lock file (``pid N: jointlab COMMAND``), read without following links."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return "unknown"
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return "unknown"
        text = os.read(fd, 200).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    finally:
        os.close(fd)
    first = text.splitlines()[0] if text else ""
    if first.isdigit():  # filelock's own marker (no fcntl): its first line is the pid
        return f"pid {first}"
    return first if first.startswith("pid ") else "unknown"

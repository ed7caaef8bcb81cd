"""A cache of python-control's designs, so that a command whose gains were designed before does not
import python-control at all.

Importing python-control 0.10 costs seconds (its package ``__init__`` pulls in scipy.signal's
backends, ``statesp``, ``nlsys``, ``timeresp`` and matplotlib's pyplot; importing
``control.statefbk`` alone runs the same ``__init__``), while the designs a run needs (placing four
poles, one Riccati equation, one ZOH discretization) take microseconds. Each python-control call of
:mod:`jointlab.control.design` therefore goes through :func:`cached`: its result arrays are stored
under a digest of

* the kind of call (``"place"``, ``"acker_per_joint"``, ``"lqr"``, ``"dlqr"``, ``"c2d_zoh"``) and
  this module's :data:`FORMAT`,
* the exact bytes, dtype and shape of every input array (A, B, the poles, Q, R, dt),
* the versions of python-control, SciPy and NumPy, which compute them, and the machine's
  architecture (a cache folder shared between machines),

so a hit returns the very float64 arrays the call returned when it was made (same file, same bytes
out), and any change of input or library is a miss that calls python-control again. Only
successful calls are stored: a refused design raises its error from python-control every time.

Where: the folder named by the environment variable :data:`CACHE_ENV` (``JOINTLAB_CACHE_DIR``);
unset, the user's cache folder (``platformdirs.user_cache_dir("jointlab")/designs``, e.g.
``~/.cache/jointlab/designs`` on Linux); set to the empty string, no cache (every design calls
python-control). Entries are ``.npz`` files of a few hundred bytes (at most :data:`MAX_ENTRIES`
of them, the least recently written removed first), written whole through a
temporary file and a rename (:func:`jointlab.io.outputs.atomic_write_bytes`), so concurrent
processes (a sweep's workers) never read half an entry. An entry that cannot be read, is corrupt,
or does not name its own digest is ignored and rewritten; a folder that cannot be written leaves
the design uncached. Nothing is ever downloaded.
"""

from __future__ import annotations

import functools
import hashlib
import io
import os
import platform
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

#: Environment variable naming the cache folder ("" turns the cache off).
CACHE_ENV = "JOINTLAB_CACHE_DIR"
#: Version of the entries' layout and digest; bumping it makes every old entry a miss.
FORMAT = 1
#: Largest entry read back [bytes] (a 100-joint LQR's K and S are about 330 kB).
MAX_ENTRY_BYTES = 8 << 20
#: Most entries kept: a store that finds more removes the least recently written until 3/4 remain
#: (a sweep over perturbed models or a tuning run designs once per model or weight).
MAX_ENTRIES = 4096
_KEY = "__digest__"


def cache_dir() -> Path | None:
    """The folder designs are cached in, or None when the cache is off (``JOINTLAB_CACHE_DIR=""``)."""
    value = os.environ.get(CACHE_ENV)
    if value is not None:
        return Path(value).expanduser() if value.strip() else None
    try:
        import platformdirs
    except ImportError:  # installed without its dependencies: no cache rather than no design
        return None
    return Path(platformdirs.user_cache_dir("jointlab", appauthor=False)) / "designs"


@functools.lru_cache(maxsize=1)
def library_versions() -> tuple[str, str, str]:
    """(python-control, SciPy, NumPy) versions, read from the installed distributions' metadata
    (without importing python-control)."""
    from importlib.metadata import PackageNotFoundError, version

    def of(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:  # pragma: no cover - a dependency of jointlab
            return "?"

    return of("control"), of("scipy"), np.__version__


def digest(kind: str, inputs: Mapping[str, np.ndarray]) -> str:
    """The hex SHA-256 naming the result of call ``kind`` on ``inputs`` with these libraries."""
    h = hashlib.sha256()
    h.update(f"jointlab-design/{FORMAT}/{kind}/{'/'.join(library_versions())}/{platform.machine()}".encode())
    for name in sorted(inputs):
        arr = np.ascontiguousarray(inputs[name])
        h.update(f"\0{name}\0{arr.dtype.str}\0{arr.shape}\0".encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def _load(path: Path, key: str) -> dict[str, np.ndarray] | None:
    import zipfile  # np.load's own format; imported here, on use

    try:
        if path.stat().st_size > MAX_ENTRY_BYTES:
            return None
        raw = path.read_bytes()
        with np.load(io.BytesIO(raw), allow_pickle=False) as entry:
            if _KEY not in entry.files or str(entry[_KEY]) != key:
                return None
            return {name: np.array(entry[name]) for name in entry.files if name != _KEY}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        return None


def _store(path: Path, key: str, result: Mapping[str, np.ndarray]) -> None:
    from jointlab.io.outputs import atomic_write_bytes

    buffer = io.BytesIO()
    np.savez(buffer, **{_KEY: np.array(key)}, **dict(result))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(path, buffer.getvalue())
        _prune(path.parent)
    except OSError:  # a read-only or full cache folder: the design stays uncached
        pass


def _prune(folder: Path) -> None:
    """Keep at most :data:`MAX_ENTRIES` entries: past that, remove the least recently written."""
    entries = [entry for entry in os.scandir(folder) if entry.name.endswith(".npz") and entry.is_file()]
    if len(entries) <= MAX_ENTRIES:
        return

    def written(entry: os.DirEntry) -> float:
        try:
            return entry.stat().st_mtime
        except OSError:  # removed by another process meanwhile
            return 0.0

    entries.sort(key=written)
    for entry in entries[: len(entries) - (3 * MAX_ENTRIES) // 4]:
        try:
            os.unlink(entry.path)
        except OSError:  # another process removed it first
            pass


def cached(kind: str, inputs: Mapping[str, np.ndarray], compute: Callable[[], Mapping[str, np.ndarray]], *,
           outputs: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The arrays named ``outputs`` that ``compute()`` returns for call ``kind`` on ``inputs``: from
    the cache when this call was made before with the same inputs and libraries; else computed
    (python-control imported by ``compute``) and stored. Errors raised by ``compute`` pass
    through, uncached."""
    inputs = {name: np.asarray(value) for name, value in inputs.items()}
    folder = cache_dir()
    key = digest(kind, inputs) if folder is not None else ""
    path = folder / f"{kind}-{key}.npz" if folder is not None else None
    if path is not None:
        hit = _load(path, key)
        if hit is not None and set(hit) == set(outputs):
            return hit
    computed = compute()
    result = {name: np.asarray(computed[name]) for name in outputs}
    if path is not None:
        _store(path, key, result)
    return result

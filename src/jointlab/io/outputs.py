"""Writing results whole or not at all: every file goes to a temporary name in its folder and is
renamed over the final name only once complete (``os.replace`` is atomic on one file system)."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

#: Significant digits of floats in table CSV files (summaries: :func:`table_csv`); run columns are
#: written exactly (:func:`csv_bytes`).
CSV_DIGITS = 15


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Environment variable naming the process a worker writes for (set by the command line, inherited
#: by the worker processes it spawns). Every temporary file carries that owner in its name, so an
#: interrupted command removes its own temporary files and its workers', and no other process's.
OWNER_ENV = "JOINTLAB_OWNER"


def owner() -> str:
    """The owner token of this process's temporary files: ``$JOINTLAB_OWNER``, else the pid."""
    token = os.environ.get(OWNER_ENV, "")
    return token if token.isdigit() else str(os.getpid())


def claim_ownership() -> str:
    """Make this process the owner of the temporary files it and its future workers write."""
    os.environ[OWNER_ENV] = str(os.getpid())
    return os.environ[OWNER_ENV]


def is_temporary(name: str) -> bool:
    """True for the name of a temporary file :func:`temporary_sibling` makes (any owner)."""
    return name.startswith(".") and ".part" in name


def is_own_temporary(name: str, token: str | None = None) -> bool:
    """True for a temporary file of owner ``token`` (default: this process's :func:`owner`)."""
    return is_temporary(name) and f".~{token or owner()}~" in name


def temporary_sibling(path: Path) -> Path:
    """A new empty file beside ``path`` (hidden, ``.part``, marked with :func:`owner`) to write into
    before :func:`publish`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.~{owner()}~", suffix=f".part{path.suffix}", dir=path.parent)
    os.close(fd)
    return Path(tmp)


def own_temporaries(folder: str | Path, token: str | None = None) -> list[Path]:
    """The temporary files of owner ``token`` (default this process's) under ``folder``."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return [p for p in folder.rglob(".*") if is_own_temporary(p.name, token) and not p.is_symlink() and p.is_file()]


def remove_own_temporaries(folder: str | Path, token: str | None = None) -> int:
    """Remove :func:`own_temporaries` under ``folder`` (what killed workers left); return how many."""
    removed = 0
    for path in own_temporaries(folder, token):
        try:
            path.unlink()
            removed += 1
        except FileNotFoundError:
            pass
    return removed


def symlink_inside(folder: str | Path) -> Path | None:
    """The first symbolic link at or under ``folder`` (not following links), else None."""
    folder = Path(folder)
    if folder.is_symlink():
        return folder
    if not folder.is_dir():
        return None
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            path = Path(root) / name
            if path.is_symlink():
                return path
    return None


class OrphanedWorker(OSError):
    """Raised in a worker process asked to publish a file after the command that started it died:
    that command's folder lock is gone, so the folder may now be another command's."""


def _parent_alive() -> bool:
    """False only in a worker process (multiprocessing) whose parent has exited."""
    import multiprocessing

    parent = multiprocessing.parent_process()
    return parent is None or parent.is_alive()


def publish(tmp: str | Path, path: str | Path) -> None:
    """Give ``tmp`` the usual new-file mode (mkstemp makes it 0600) and rename it onto ``path``.

    In a worker process whose parent command has died, nothing is published (the temporary file is
    removed and :class:`OrphanedWorker` raised): the folder's lock died with the command."""
    if not _parent_alive():
        Path(tmp).unlink(missing_ok=True)
        raise OrphanedWorker(errno.ESRCH, f"not publishing {path}: the command that started this worker has exited")
    os.chmod(tmp, 0o666 & ~_umask())
    os.replace(tmp, path)


@contextlib.contextmanager
def atomic_target(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``, on error it is removed."""
    path = Path(path)
    tmp = temporary_sibling(path)
    try:
        yield tmp
        publish(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, payload: bytes) -> Path:
    """Write ``payload`` to ``path`` through a temporary file in the same folder."""
    with atomic_target(path) as tmp:
        tmp.write_bytes(payload)
    return Path(path)


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, data: Any) -> Path:
    return atomic_write_text(path, json.dumps(data, indent=2, sort_keys=True, default=_jsonable) + "\n")


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, complex):
        return [value.real, value.imag]
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


#: Rows from which a CSV is formatted in parts, one thread each (pyarrow formats without the GIL).
CSV_PART_ROWS = 20_000


def csv_bytes(columns: Mapping[str, np.ndarray]) -> bytes:
    """CSV of equal-length columns, with a header line: each float in its shortest decimal form
    that reads back as the same double (``nan``, ``inf``, ``-inf``, ``-0`` for those values).

    Written by pyarrow's CSV writer (C++, column at a time; about a quarter of the time of
    formatting ``%.15g`` text from Python, measured on a 20 s run's columns). Every value reads
    back bit for bit (``np.loadtxt``, pandas, pyarrow, ``float()``), where ``%.15g`` text, written
    before, was up to about 1e-15 relative off. The bytes are the same for the same columns.
    A long run (at least :data:`CSV_PART_ROWS` rows a core) is formatted in consecutive blocks of
    rows, one thread per core, joined in order: the same bytes in about half the time on 2 cores.
    """
    names = list(columns)
    header = (",".join(names) + "\n").encode("utf-8")
    arrays = [np.ascontiguousarray(columns[k], dtype=float) for k in names]
    lengths = {a.shape for a in arrays}
    if len(lengths) > 1 or any(a.ndim != 1 for a in arrays):
        raise ValueError(f"columns: expected 1-D arrays of one length, got shapes {[a.shape for a in arrays]}")
    rows = arrays[0].size if arrays else 0
    if rows == 0:
        return header
    parts = max(1, min(os.cpu_count() or 1, rows // CSV_PART_ROWS))
    if parts == 1:
        return header + _csv_rows(arrays)
    from concurrent.futures import ThreadPoolExecutor  # noqa: PLC0415

    edges = np.linspace(0, rows, parts + 1).round().astype(int)
    with ThreadPoolExecutor(parts) as pool:
        blocks = list(pool.map(lambda lo_hi: _csv_rows([a[lo_hi[0]:lo_hi[1]] for a in arrays]),
                               zip(edges[:-1], edges[1:])))
    return header + b"".join(blocks)


def _csv_rows(arrays: list[np.ndarray]) -> bytes:
    """The CSV text of the rows of equal-length contiguous float64 ``arrays`` (no header)."""
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.csv as pacsv  # noqa: PLC0415

    # from the arrays' own buffers: pa.array() would import pandas (0.4 s) to look for its types
    table = pa.Table.from_arrays([pa.Array.from_buffers(pa.float64(), a.size, [None, pa.py_buffer(a)]) for a in arrays],
                                 names=[f"c{i}" for i in range(len(arrays))])
    sink = pa.BufferOutputStream()
    pacsv.write_csv(table, sink, pacsv.WriteOptions(include_header=False, quoting_style="none"))
    return sink.getvalue().to_pybytes()


def csv_text(columns: Mapping[str, np.ndarray]) -> str:
    """:func:`csv_bytes` as text."""
    return csv_bytes(columns).decode("ascii")


def write_csv(path: str | Path, columns: Mapping[str, np.ndarray]) -> Path:
    """Write :func:`csv_bytes` of ``columns`` to ``path`` atomically."""
    return atomic_write_bytes(path, csv_bytes(columns))


def table_csv(rows: list[Mapping[str, Any]]) -> str:
    """CSV of a list of flat records (the union of their keys, in first-seen order)."""
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    lines = [",".join(keys)]
    for row in rows:
        lines.append(",".join(_csv_cell(row.get(k, "")) for k in keys))
    return "\n".join(lines) + "\n"


def _csv_cell(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"%.{CSV_DIGITS}g" % value
    return str(value)


def table_markdown(rows: list[Mapping[str, Any]]) -> str:
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    out = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for row in rows:
        out.append("| " + " | ".join(_cell(row.get(k, "")) for k in keys) + " |")
    return "\n".join(out) + "\n"


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)

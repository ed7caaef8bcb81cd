"""A run's time series for the page, read from its CSV (``t, q1.., dq1.., qd1.., dqd1.., e1..,
u1.., ...``): positions q and targets q_d [rad], errors e [rad], motor torques tau_m = u [N·m] and
joint speeds q̇ [rad/s], thinned for the screen, and their peaks over the whole run.

Thinning keeps peaks: a run longer than :data:`FULL_ROWS` rows is cut into :data:`BUCKETS` equal
spans of rows, and each span keeps its first and last row and the rows of the smallest and largest
value of every plotted series, so a spike one row wide is still drawn. Numbers go to the page as
float32 (7 significant digits, the plots' resolution is far coarser).
"""

from __future__ import annotations

import base64
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from jointlab.io.runs import parse_rows

#: Runs up to this many rows are drawn whole.
FULL_ROWS = 4000
#: Spans of rows a longer run is thinned to (each keeps up to 2 + 2 per series rows).
BUCKETS = 1000
#: Largest CSV read for the page [bytes]; a larger one is a marked gap.
MAX_CSV_BYTES = 512 * 1024 * 1024

#: The column groups read from a run's CSV (the rest, e.g. tau and dqd, is not converted).
READ = ("q", "qd", "e", "u", "dq")
#: The series the page plots, by column prefix: key -> (label, unit).
PLOTTED = {"q": ("q", "rad"), "e": ("e", "rad"), "u": ("τ_m", "N·m"), "dq": ("q̇", "rad/s")}


class SeriesError(ValueError):
    """A run's CSV that cannot be drawn (missing, unreadable, malformed): the page shows why."""


@dataclass(frozen=True)
class RunSeries:
    """One run's columns as arrays.

    Attributes:
        t: times [s], shape (rows,).
        columns: column prefix ("q", "qd", "e", "u", "dq") -> (rows, n) array.
        n: joint count.
    """

    t: np.ndarray
    columns: dict[str, np.ndarray]
    n: int

    def peak(self, key: str) -> np.ndarray | None:
        """max |column| per joint over the finite rows [its unit], or None without the column."""
        values = self.columns.get(key)
        if values is None:
            return None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmax(np.where(np.isfinite(values), np.abs(values), np.nan), axis=0) if len(values) else None


_COLUMN = re.compile(r"^([a-z_]+?)(\d+)$")


def read_series(path: Path) -> RunSeries:
    """The run CSV at ``path`` as :class:`RunSeries`; :class:`SeriesError` (one line) if it cannot be."""
    try:
        size = path.stat().st_size
        if size > MAX_CSV_BYTES:
            raise SeriesError(f"{path.name}: {size} bytes, more than the page reads ({MAX_CSV_BYTES})")
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise SeriesError(f"{path.name}: cannot be read ({exc.strerror or exc})") from None
    head, _, body = raw.partition(b"\n")
    try:
        names = head.decode("ascii").strip().split(",")
    except UnicodeDecodeError:
        raise SeriesError(f"{path.name}: the header is not a CSV header") from None
    if not names or names[0] != "t":
        raise SeriesError(f"{path.name}: the first column is {names[0]!r}, expected 't'")
    groups: dict[str, list[tuple[int, int]]] = {}
    for k, name in enumerate(names[1:], start=1):
        m = _COLUMN.match(name)
        if m and m.group(1) in READ:
            groups.setdefault(m.group(1), []).append((int(m.group(2)), k))
    if "q" not in groups:
        raise SeriesError(f"{path.name}: no joint position columns q1, q2, ...")
    n = len(groups["q"])
    groups = {key: sorted(cols) for key, cols in groups.items() if len(cols) == n}
    used = [0] + sorted(k for cols in groups.values() for _, k in cols)  # only these are converted
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = parse_rows(body, len(names), usecols=used)
    except ValueError as exc:
        raise SeriesError(f"{path.name}: not a table of numbers ({str(exc).splitlines()[0][:120]})") from None
    if data.size == 0:
        raise SeriesError(f"{path.name}: no rows")
    where = {k: i for i, k in enumerate(used)}
    columns = {key: data[:, [where[k] for _, k in cols]] for key, cols in groups.items()}
    return RunSeries(t=data[:, 0], columns=columns, n=n)


def thin_rows(series: RunSeries, keys: tuple[str, ...]) -> np.ndarray:
    """Row indices kept for the screen (all rows of a short run; see the module's docstring)."""
    rows = len(series.t)
    if rows <= FULL_ROWS:
        return np.arange(rows)
    edges = np.linspace(0, rows, BUCKETS + 1).astype(int)
    starts, width = edges[:-1], int(np.max(np.diff(edges)))
    keep = [starts, edges[1:] - 1]
    span = np.minimum(starts[:, None] + np.arange(width)[None, :], rows - 1)  # (BUCKETS, width) row indices
    for key in keys:
        values = series.columns.get(key)
        if values is None:
            continue
        for j in range(values.shape[1]):
            v = np.nan_to_num(values[span, j], nan=0.0, posinf=1e300, neginf=-1e300)
            keep.append(span[np.arange(BUCKETS), np.argmin(v, axis=1)])
            keep.append(span[np.arange(BUCKETS), np.argmax(v, axis=1)])
    return np.unique(np.concatenate(keep))


def packed(values: np.ndarray) -> str:
    """``values`` (1-D) as base64 of little-endian float32 (7 significant digits, NaN a gap in the
    line): the page decodes it into a ``Float32Array``. Text of the same numbers takes several
    times longer to write and to parse."""
    return base64.b64encode(np.ascontiguousarray(values, dtype="<f4").tobytes()).decode("ascii")


def payload(series: RunSeries) -> dict[str, Any]:
    """The thinned series of one run, packed (:func:`packed`) per joint:
    ``{"t": "...", "q": ["joint 1", ...], "qd": [...], ...}``."""
    keys = tuple(k for k in ("q", "qd", "e", "u", "dq") if k in series.columns)
    rows = thin_rows(series, keys)
    out: dict[str, Any] = {"t": packed(series.t[rows])}
    for key in keys:
        values = series.columns[key][rows]
        out[key] = [packed(values[:, j]) for j in range(values.shape[1])]
    return out

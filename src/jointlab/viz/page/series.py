"""A run's time series for the page, read from its CSV (``t, q1.., dq1.., qd1.., dqd1.., e1..,
u1.., ...``): positions q and targets q_d [rad], errors e [rad], motor torques tau_m = u [N·m] and
joint speeds q̇ [rad/s], thinned for the screen, and their peaks over the whole run.

Thinning keeps peaks: a run longer than :data:`FULL_ROWS` rows is cut into :data:`BUCKETS` equal
spans of rows, and each span keeps its first and last row and the rows of the smallest and largest
value of every plotted series, so a spike one row wide is still drawn. Numbers are rounded to
:data:`DIGITS` significant digits of each series' largest magnitude (the plots' resolution).
"""

from __future__ import annotations

import io
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: Runs up to this many rows are drawn whole.
FULL_ROWS = 4000
#: Spans of rows a longer run is thinned to (each keeps up to 2 + 2 per series rows).
BUCKETS = 1000
#: Significant digits kept of each series (relative to its largest magnitude).
DIGITS = 5
#: Largest CSV read for the page [bytes]; a larger one is a marked gap.
MAX_CSV_BYTES = 512 * 1024 * 1024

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
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = np.loadtxt(io.BytesIO(body), delimiter=",", ndmin=2, dtype=float)
    except ValueError as exc:
        raise SeriesError(f"{path.name}: not a table of numbers ({str(exc).splitlines()[0][:120]})") from None
    if data.size == 0:
        raise SeriesError(f"{path.name}: no rows")
    if data.shape[1] != len(names):
        raise SeriesError(f"{path.name}: {data.shape[1]} columns, the header names {len(names)}")
    groups: dict[str, list[tuple[int, int]]] = {}
    for k, name in enumerate(names[1:], start=1):
        m = _COLUMN.match(name)
        if m:
            groups.setdefault(m.group(1), []).append((int(m.group(2)), k))
    if "q" not in groups:
        raise SeriesError(f"{path.name}: no joint position columns q1, q2, ...")
    n = len(groups["q"])
    columns = {key: data[:, [k for _, k in sorted(cols)]] for key, cols in groups.items() if len(cols) == n}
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


def rounded(values: np.ndarray, digits: int = DIGITS) -> list:
    """``values`` as a list rounded to ``digits`` significant digits of its largest finite
    magnitude (each row on its own for a 2-D array); non-finite values become None (a gap in the
    line)."""
    if values.ndim == 2:
        return [rounded(row, digits) for row in values]
    finite = np.isfinite(values)
    big = float(np.max(np.abs(values[finite]))) if finite.any() else 0.0
    decimals = digits - 1 - (int(math.floor(math.log10(big))) if big > 0 else 0)
    out = np.round(np.where(finite, values, 0.0), max(-300, min(decimals, 15)))
    listed = out.tolist()
    if finite.all():
        return listed
    return [v if ok else None for v, ok in zip(listed, finite.tolist())]


def payload(series: RunSeries) -> dict[str, Any]:
    """The thinned, rounded series of one run, per joint: ``{"t": [...], "q": [[joint 1], ...], ...}``."""
    keys = tuple(k for k in ("q", "qd", "e", "u", "dq") if k in series.columns)
    rows = thin_rows(series, keys)
    out: dict[str, Any] = {"t": rounded(series.t[rows], 9)}
    for key in keys:
        out[key] = rounded(series.columns[key][rows].T)
    return out

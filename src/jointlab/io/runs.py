"""Read the simulator's run files back: one ``<controller>.csv`` (+ ``<controller>.json``) per run.

CSV header: ``t,q1..qn,dq1..dqn,qd1..qdn,dqd1..dqdn,e1..en,u1..un,tau1..taun`` and optionally
more per-joint groups such as ``s1..sn`` (sliding surface) and ``d1..dn`` (disturbance
estimate). Units: t [s]; q, qd, e = qd - q [rad]; dq, dqd [rad/s]; u = motor torque tau_m [N·m];
tau = joint torque [N·m]. One row per control step (1 ms). The JSON beside it holds metadata,
at least ``controller``, ``experiment``, ``arm`` (ArmParams.to_dict() of a planar plant, else
null) or ``robot`` ({"mjcf": path, "urdf": path} of a plant given by files), and ``complete``.
"""

from __future__ import annotations

import csv
import io
import json
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from jointlab.errors import ConfigError
from jointlab.io.validate import (MAX_JSON_BYTES, MAX_RUN_BYTES, check_input_file, decode_input_text, read_input_bytes,
                                 read_input_text)

#: Per-joint column groups every run file has, in order.
REQUIRED_GROUPS = ("q", "dq", "qd", "dqd", "e", "u", "tau")

#: CSV files in an experiment folder that are not runs.
NON_RUN_FILES = frozenset({"summary.csv"})

#: Stems an experiment folder uses for its own files and folders (summary.csv/.md, plots.json and
#: plots/, controller_model.urdf, plant.xml, videos/ and videos/grid.mp4, the top folder's
#: reproduction.md and index.html): no controller may be named so (compared case-insensitively,
#: for file systems that fold case), or its files would overwrite them.
RESERVED_NAMES = frozenset({"summary", "plots", "controller_model", "plant", "videos", "grid", "reproduction", "index"})

_COLUMN = re.compile(r"^([A-Za-z_]+?)(\d+)$")


@dataclass(frozen=True)
class RunData:
    """One closed-loop run, as arrays. All arrays are read-only.

    Attributes:
        name: controller name (the CSV file's stem).
        t: time [s], shape (N,), strictly increasing.
        q, dq: joint positions [rad] and velocities [rad/s], shape (N, n).
        qd, dqd: target positions [rad] and velocities [rad/s], shape (N, n).
        e: tracking error qd - q [rad], shape (N, n).
        u: motor torque tau_m [N·m], shape (N, n).
        tau: joint torque [N·m], shape (N, n).
        extras: further per-joint groups by prefix, e.g. ``"s"`` (sliding surface), ``"d"``
            (disturbance estimate), each (N, n).
        metadata: the sibling JSON's content, ``{}`` if there is none.
        path: the CSV file it was read from (None if built in memory).
    """

    name: str
    t: np.ndarray = field(repr=False)
    q: np.ndarray = field(repr=False)
    dq: np.ndarray = field(repr=False)
    qd: np.ndarray = field(repr=False)
    dqd: np.ndarray = field(repr=False)
    e: np.ndarray = field(repr=False)
    u: np.ndarray = field(repr=False)
    tau: np.ndarray = field(repr=False)
    extras: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    metadata: dict[str, Any] = field(default_factory=dict, repr=False)
    path: Path | None = None

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float)
        if t.ndim != 1 or t.size == 0:
            raise ConfigError(f"run {self.name!r}: t: expected a non-empty 1-D array, got shape {t.shape}")
        if t.size > 1 and not np.all(np.diff(t) > 0):
            k = int(np.argmax(~(np.diff(t) > 0)))
            raise ConfigError(f"run {self.name!r}: t: expected strictly increasing times, row {k + 2} has t={t[k + 1]!r} after {t[k]!r}")
        t.setflags(write=False)
        object.__setattr__(self, "t", t)
        n = None
        for key in REQUIRED_GROUPS:
            a = np.array(getattr(self, key), dtype=float)
            if a.ndim != 2 or a.shape[0] != t.size or (n is not None and a.shape[1] != n):
                raise ConfigError(f"run {self.name!r}: {key}: expected shape ({t.size}, {n or 'n'}), got {a.shape}")
            n = a.shape[1]
            a.setflags(write=False)
            object.__setattr__(self, key, a)
        extras = {}
        for key, value in dict(self.extras).items():
            a = np.array(value, dtype=float)
            if a.shape != (t.size, n):
                raise ConfigError(f"run {self.name!r}: extras[{key!r}]: expected shape ({t.size}, {n}), got {a.shape}")
            a.setflags(write=False)
            extras[key] = a
        object.__setattr__(self, "extras", extras)
        object.__setattr__(self, "metadata", dict(self.metadata))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def duration(self) -> float:
        """t[-1] - t[0] [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def experiment(self) -> str:
        """Experiment name from the metadata, else the CSV's folder name, else ``""``."""
        if "experiment" in self.metadata:
            return str(self.metadata["experiment"])
        return self.path.parent.name if self.path is not None else ""

    @property
    def complete(self) -> bool:
        """False when the metadata says the run stopped early (e.g. diverged)."""
        return bool(self.metadata.get("complete", True))


def _parse_header(path: Path, header: list[str]) -> tuple[int, dict[str, list[int]]]:
    """Number of joints and, per group, the column indices of joints 1..n in order."""
    if not header or header[0].strip() != "t":
        raise ConfigError(f"{path}: header: expected the first column to be 't', got {header[:1]}")
    groups: dict[str, dict[int, int]] = {}
    for col, raw in enumerate(header[1:], start=1):
        name = raw.strip()
        match = _COLUMN.match(name)
        if match is None:
            raise ConfigError(f"{path}: header column {col + 1} {name!r}: expected a group name and joint number such as 'q1'")
        prefix, joint = match.group(1), int(match.group(2))
        if joint in groups.setdefault(prefix, {}):
            raise ConfigError(f"{path}: header: column {name!r} appears twice")
        groups[prefix][joint] = col
    missing = [g for g in REQUIRED_GROUPS if g not in groups]
    if missing:
        raise ConfigError(f"{path}: header: missing column groups {', '.join(g + '1..' for g in missing)}; expected {', '.join(REQUIRED_GROUPS)}")
    n = len(groups["q"])
    out = {}
    for prefix, cols in groups.items():
        if sorted(cols) != list(range(1, n + 1)):
            raise ConfigError(f"{path}: header: group {prefix!r} has joints {sorted(cols)}, expected 1..{n} (as q)")
        out[prefix] = [cols[j] for j in range(1, n + 1)]
    return n, out


def read_json(path: Path) -> Any:
    """The JSON document at ``path`` (a regular UTF-8 file of sane size); else a one-line ConfigError."""
    text = read_input_text(path, "JSON", max_bytes=MAX_JSON_BYTES)
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ConfigError(f"{path}: not readable JSON: {exc}") from None


def _read_metadata(csv_path: Path) -> dict[str, Any]:
    json_path = csv_path.with_suffix(".json")
    if not json_path.exists():
        return {}
    data = read_json(json_path)
    if not isinstance(data, dict):
        raise ConfigError(f"{json_path}: expected a JSON object, got {type(data).__name__}")
    return data


def _floats(column) -> np.ndarray:
    """A pyarrow float64 column without nulls as a NumPy array, read from its data buffers
    (``to_numpy`` would import pandas, 0.4 s, to look for its types)."""
    parts = [np.frombuffer(chunk.buffers()[1], dtype="<f8", count=len(chunk), offset=8 * chunk.offset)
             for chunk in column.chunks]
    return np.concatenate(parts) if parts else np.empty(0)


def parse_rows(body: bytes, columns: int, *, usecols: Sequence[int] | None = None) -> np.ndarray:
    """The rows of a run CSV after its header, as a (rows, columns) float array (only the columns
    ``usecols``, in that order, when given); (0, k) for no rows.

    pyarrow's CSV reader parses them (correctly rounded, as NumPy's parser; several times faster
    than ``np.loadtxt``). Text it does not take as ``columns`` numbers a row (an empty field, a
    word, a row of another length, a comment line) is parsed again by ``np.loadtxt``, so a
    malformed file raises NumPy's ValueError, which the callers give as their one-line messages.
    """
    import pyarrow as pa  # noqa: PLC0415
    import pyarrow.csv as pacsv  # noqa: PLC0415

    names = [f"c{i}" for i in range(columns)]
    wanted = list(range(columns)) if usecols is None else list(usecols)
    try:
        table = pacsv.read_csv(
            pa.py_buffer(body),
            read_options=pacsv.ReadOptions(column_names=names),
            parse_options=pacsv.ParseOptions(quote_char=False),
            convert_options=pacsv.ConvertOptions(column_types={names[k]: pa.float64() for k in wanted},
                                                 include_columns=[names[k] for k in wanted], null_values=[],
                                                 strings_can_be_null=False, quoted_strings_can_be_null=False))
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
        table = None
    if table is not None and table.num_rows and all(c.null_count == 0 for c in table.columns):
        return np.column_stack([_floats(c) for c in table.columns])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "input contained no data": the callers check
        data = np.loadtxt(io.BytesIO(body), delimiter=",", ndmin=2, dtype=float,
                          usecols=None if usecols is None else wanted)
    return data


def load_run(csv_path: str | Path) -> RunData:
    """Read one run CSV (and its sibling JSON metadata, if present) into a :class:`RunData`.

    Raises a one-line :class:`ConfigError` naming the file for anything that is not a whole run:
    not a regular file, too large, not UTF-8 text (binary), a bad header, malformed rows, or no
    rows at all (a run that stopped at step 0: the error says so when its JSON records the stop).
    """
    path = Path(csv_path)
    raw = read_input_bytes(path, "run CSV", max_bytes=MAX_RUN_BYTES)
    if not raw.isascii():  # a run CSV is ASCII; anything else is checked as UTF-8 (one-line error if not)
        decode_input_text(path, "run CSV", raw)
    if b"\x00" in raw:
        raise ConfigError(f"{path}: holds NUL bytes; expected run CSV text")
    first, _, body = raw.partition(b"\n")
    try:
        header = next(csv.reader([first.decode("utf-8")]), [])
    except csv.Error as exc:
        raise ConfigError(f"{path}: header: {exc}") from None
    n, groups = _parse_header(path, header)
    try:
        table = parse_rows(body, len(header))
    except ValueError as exc:
        raise ConfigError(f"{path}: malformed data: {' '.join(str(exc).split())}") from None
    if table.shape[0] == 0:
        meta = _metadata_or_empty(path)
        stop = f" (the run stopped at step 0: {meta['failure']})" if meta.get("failure") else ""
        raise ConfigError(f"{path}: no data rows after the header{stop}")
    if table.shape[1] != len(header):
        raise ConfigError(f"{path}: rows have {table.shape[1]} values, the header has {len(header)} columns")
    columns = {prefix: table[:, cols] for prefix, cols in groups.items()}
    return RunData(
        name=path.stem,
        t=table[:, 0],
        **{g: columns.pop(g) for g in REQUIRED_GROUPS},
        extras=columns,
        metadata=_read_metadata(path),
        path=path,
    )


def _metadata_or_empty(csv_path: Path) -> dict[str, Any]:
    try:
        return _read_metadata(csv_path)
    except ConfigError:
        return {}


def _summary_order(exp_dir: Path) -> list[str]:
    """Controller names in the order of ``summary.csv`` (column 'controller', else the first);
    none when it is missing or unreadable (binary, not a regular file, malformed)."""
    summary = exp_dir / "summary.csv"
    if not summary.exists():
        return []
    try:
        rows = list(csv.reader(io.StringIO(read_input_text(summary, "summary", max_bytes=MAX_JSON_BYTES))))
    except (ConfigError, csv.Error):
        return []
    if not rows:
        return []
    header = [h.strip() for h in rows[0]]
    col = header.index("controller") if "controller" in header else 0
    return [r[col].strip() for r in rows[1:] if len(r) > col and r[col].strip()]


def _is_run_file(path: Path) -> bool:
    """A CSV with a sibling JSON is a run; otherwise a regular file whose header starts with 't,'."""
    if path.name in NON_RUN_FILES or path.name.startswith("."):
        return False
    if path.with_suffix(".json").exists():
        return True
    try:
        check_input_file(path, "run CSV", max_bytes=MAX_RUN_BYTES)
        with path.open("rb") as fh:
            head = fh.read(4096)
        first = next(csv.reader([head.split(b"\n", 1)[0].decode("utf-8")]), [])
    except (ConfigError, OSError, UnicodeDecodeError, csv.Error):
        return False
    return bool(first) and first[0].strip() == "t"


def load_experiment(exp_dir: str | Path) -> dict[str, RunData]:
    """Every run in an experiment folder, by controller name.

    Ordered as listed in ``exp_dir/summary.csv`` when it exists (names it does not list follow,
    sorted), else sorted by name. Raises :class:`ConfigError` if the folder is missing or holds
    no run CSVs, or if a run CSV is malformed (naming the file and the problem).
    """
    runs, skipped = load_runs(exp_dir)
    if skipped:
        raise ConfigError(skipped[0][1])
    return runs


def load_runs(exp_dir: str | Path) -> tuple[dict[str, RunData], list[tuple[str, str]]]:
    """The runs of an experiment folder that can be read, and the ones that cannot.

    Returns (runs by controller name, ordered as :func:`load_experiment` orders them;
    [(name, one-line reason)] of the run files that are not whole runs: no rows, a run that stopped
    at step 0, binary or malformed files). Raises :class:`ConfigError` if the folder is missing or
    no run can be read (naming the first reason).
    """
    exp_dir = Path(exp_dir)
    if not exp_dir.is_dir():
        raise ConfigError(f"{exp_dir}: not a directory; expected an experiment output folder")
    files = sorted(p for p in exp_dir.glob("*.csv") if _is_run_file(p))
    if not files:
        raise ConfigError(f"{exp_dir}: no run CSVs (<controller>.csv) found")
    runs: dict[str, RunData] = {}
    skipped: list[tuple[str, str]] = []
    for path in files:
        try:
            runs[path.stem] = load_run(path)
        except ConfigError as exc:
            skipped.append((path.stem, str(exc)))
    if not runs:
        raise ConfigError(f"{exp_dir}: no run can be read; {skipped[0][1]}")
    order = [name for name in _summary_order(exp_dir) if name in runs]
    order += [name for name in sorted(runs) if name not in order]
    return {name: runs[name] for name in order}, skipped

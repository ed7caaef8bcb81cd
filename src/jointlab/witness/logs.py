"""The authors' logged runs: reading them, replaying them through the port, identifying a_r.

A few of the CSV files of RickyMexx/ttc-decentralized's ``data/`` (Apache-2.0, © Riccardo Caprari
and Emanuele Giacomini; see ``data/NOTICE``) ship gzipped beside this module. :func:`load_log`
reads one (a shipped name such as ``"exp_reg_nom_pd"`` or a path to any of their CSVs, plain or
``.gz``); :func:`replay` runs the port on the same configuration and returns the largest
difference, either over the whole free run from the initial state (``mode="free"``) or one
iteration at a time from each logged row (``mode="row"``). A missing or damaged file is a
:class:`~jointlab.errors.ConfigError` naming the file, the row and what was expected.
"""

from __future__ import annotations

import functools
import gzip
import re
import zlib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from jointlab.errors import ConfigError
from jointlab.witness import loop as _loop
from jointlab.witness.loop import AuthorsGains, AuthorsTable
from jointlab.witness.model import AuthorsArm, Corrections

__all__ = ["LogSpec", "Replay", "logs_folder", "shipped_logs", "log_spec", "load_log", "replay", "mismatch_coefficients"]

#: The authors' CSV header (MATLAB writetable of exp_main.m lines 147–161).
HEADER = ",".join(AuthorsTable.COLUMNS)
#: Rows in each of their logs (T = 2000 ms); the circle log has 10000.
ROWS = 2000
#: The fbl mismatch logs that a_r is identified from.
IDENTIFICATION_LOGS = ("exp_reg_real_fbl", "exp_track_real_fbl")

_NAME = re.compile(r"^exp_(reg|track)_(nom|real)_(fbl|pd|pp_er|pp_sm|pp|lqr)(_\w+)?$")
#: Logs written with gains other than :class:`AuthorsGains`' defaults (exp_main.m as at HEAD).
_GAINS = {
    "exp_track_real_pp_sm": {"gamma_sm": (1.0, 1.1), "phi_sm": (0.6, 0.5)},
    "exp_reg_nom_lqr_1": {"r_lqr": (1.0, 1.0)},
    "exp_reg_nom_lqr_2": {"q_lqr": (1.2, 1.2, 1.5, 1.5), "r_lqr": (1.0, 1.0)},
}


@dataclass(frozen=True)
class LogSpec:
    """What wrote a log: the controller, experiment, mismatch (and its factor n_r) and gains."""

    name: str
    controller: str
    experiment: str
    mismatch: bool
    gains: AuthorsGains
    n_r: float = _loop.N_R


@dataclass(frozen=True)
class Replay:
    """The port against one log.

    Attributes:
        spec: the log's configuration.
        mode: "free" (whole run from the initial state) or "row" (one iteration from each row).
        max_q: largest |Δq| over the rows [rad].
        max_all: largest difference over all 12 columns [their units].
        worst_row: the row of ``max_q``.
        rows: rows compared.
    """

    spec: LogSpec
    mode: str
    max_q: float
    max_all: float
    worst_row: int
    rows: int


def logs_folder():
    """The folder the shipped logs are read from (``data/`` beside this module): every reader of a
    shipped name, the identification of a_r included, goes through this one function."""
    return resources.files("jointlab.witness") / "data"


def shipped_logs() -> tuple[str, ...]:
    """Names of the authors' logs shipped with jointlab."""
    return tuple(sorted(p.name[: -len(".csv.gz")] for p in logs_folder().iterdir() if p.name.endswith(".csv.gz")))


def _stem(source) -> str:
    name = Path(str(source)).name
    for ext in (".gz", ".csv"):
        if name.endswith(ext):
            name = name[: -len(ext)]
    return name


def log_spec(source) -> LogSpec:
    """The configuration that wrote the log named like ``source`` (their file-name scheme
    ``exp_<reg|track>_<nom|real>_<controller>[extra]``, ``exp_free`` or ``exp_gravity_<nom|real>``)."""
    name = _stem(source)
    if name == "exp_free":
        return LogSpec(name, "free", "regulation", False, AuthorsGains())
    if name in ("exp_gravity_nom", "exp_gravity_real"):  # exp_gravity_nom_real.m
        # exp_gravity_nom_real.m as it wrote exp_gravity_real.csv (commit 2863d70): n_r = 0.001
        return LogSpec(name, "gravity", "hold", name.endswith("real"), AuthorsGains(), 0.001)
    match = _NAME.match(name)
    if match is None:
        raise ConfigError(f"{source}: not one of the authors' log names (exp_<reg|track>_<nom|real>_<controller>, "
                          f"exp_free or exp_gravity_<nom|real>); shipped: {', '.join(shipped_logs())}")
    kind, cond, controller, _extra = match.groups()
    gains = AuthorsGains(**_GAINS.get(name, {}))
    return LogSpec(name, controller, "regulation" if kind == "reg" else "tracking", cond == "real", gains)


def _read_text(source) -> tuple[str, str]:
    path = Path(str(source))
    if path.suffix in (".csv", ".gz") or path.parent != Path("."):
        label = str(path)
        if not path.is_file():
            raise ConfigError(f"{label}: no such log file")
        raw = path.read_bytes()
    else:
        label = str(source)
        entry = logs_folder() / f"{label}.csv.gz"
        if not entry.is_file():
            raise ConfigError(f"{label}: no such shipped log; shipped: {', '.join(shipped_logs())}")
        raw = entry.read_bytes()
        path = Path(f"{label}.csv.gz")
    if path.suffix == ".gz" or raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError, zlib.error) as exc:
            raise ConfigError(f"{label}: damaged gzip data ({exc})") from None
    try:
        return label, raw.decode("ascii")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{label}: expected an ASCII CSV, got byte {raw[exc.start]:#04x} at offset {exc.start}") from None


def load_log(source, *, rows: int | None = ROWS) -> AuthorsTable:
    """One of the authors' logs as an :class:`AuthorsTable` (their units). ``source``: a shipped
    name (:func:`shipped_logs`) or a path to a CSV, plain or gzipped. ``rows``: the data rows
    expected (None: any number ≥ 2)."""
    label, text = _read_text(source)
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        got = lines[0][:80] if lines else "an empty file"
        raise ConfigError(f"{label}: line 1: expected the header {HEADER!r}, got {got!r}")
    body = [line for line in lines[1:] if line.strip()]
    if rows is not None and len(body) != rows:
        raise ConfigError(f"{label}: expected {rows} data rows, got {len(body)} (a truncated or extended log)")
    if len(body) < 2:
        raise ConfigError(f"{label}: expected at least 2 data rows, got {len(body)}")
    X = np.empty((len(body), 12))
    for k, line in enumerate(body):
        cells = line.split(",")
        if len(cells) != 12:
            raise ConfigError(f"{label}: line {k + 2}: expected 12 comma-separated numbers, got {len(cells)}")
        try:
            X[k] = [float(c) for c in cells]
        except ValueError:
            bad = next(c for c in cells if not _is_float(c))
            raise ConfigError(f"{label}: line {k + 2}: expected a number, got {bad[:40]!r}") from None
        if not np.all(np.isfinite(X[k])):
            col = AuthorsTable.COLUMNS[int(np.flatnonzero(~np.isfinite(X[k]))[0])]
            raise ConfigError(f"{label}: line {k + 2}, column {col}: expected a finite number, got {X[k][AuthorsTable.COLUMNS.index(col)]}")
    return AuthorsTable.from_matrix(X)


def _is_float(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _fbl_regressor(table: AuthorsTable, gains: AuthorsGains) -> tuple[np.ndarray, np.ndarray]:
    """Rows (Φ, y) with Φ a = y − D q̇ for fbl's logged torque, from the rows its clamp left alone."""
    q, dq = table.q[:-1], table.dq[:-1]
    u, e = table.u[1:], table.err[1:]
    e_prev = np.vstack([table.err[:1], table.err[1:-1]])
    y = gains.kp_fbl * e + gains.kd_fbl * (e - e_prev)
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
    zero = np.zeros_like(c2)
    coriolis1 = -s2 * dq[:, 1] * dq[:, 0] - s2 * (dq[:, 0] + dq[:, 1]) * dq[:, 1]
    row1 = np.column_stack([y[:, 0], c2 * (2 * y[:, 0] + y[:, 1]) + coriolis1, y[:, 1], c1, c12])
    row2 = np.column_stack([zero, c2 * y[:, 0] + s2 * dq[:, 0] ** 2, y[:, 0] + y[:, 1], zero, c12])
    free = np.all(np.abs(u) < 5.0, axis=1)
    D = np.array(AuthorsArm().D)
    Phi = np.vstack([row1[free], row2[free]])
    rhs = np.concatenate([(u[:, 0] - D[0] * dq[:, 0])[free], (u[:, 1] - D[1] * dq[:, 1])[free]])
    return Phi, rhs


def _identified() -> tuple[tuple[float, ...], float]:
    return _identified_in(str(logs_folder()))


@functools.lru_cache(maxsize=4)
def _identified_in(folder: str) -> tuple[tuple[float, ...], float]:
    """The fit on the logs of ``folder`` (cached per folder: another folder is read afresh)."""
    blocks = [_fbl_regressor(load_log(name), log_spec(name).gains) for name in IDENTIFICATION_LOGS]
    Phi = np.vstack([b[0] for b in blocks])
    rhs = np.concatenate([b[1] for b in blocks])
    if np.linalg.matrix_rank(Phi) < 5:
        raise ConfigError(f"{', '.join(IDENTIFICATION_LOGS)}: the logs do not determine a_r (rank < 5)")
    a_r, *_ = np.linalg.lstsq(Phi, rhs, rcond=None)
    return tuple(float(x) for x in a_r), float(np.max(np.abs(Phi @ a_r - rhs)))


def mismatch_coefficients() -> np.ndarray:
    """a_r, the coefficients the authors' controllers saw under mismatch (their units, their g0 and
    gravity form), identified by least squares from their fbl mismatch logs
    (:data:`IDENTIFICATION_LOGS`): fbl's torque M(q) y + C q̇ + D q̇ + g(q) is linear in a."""
    return np.array(_identified()[0])


def identification_residual() -> float:
    """Largest |Φ a_r − y| of :func:`mismatch_coefficients`' fit [kg·m²/ms²]."""
    return _identified()[1]


def gravity_log_coefficients(table: AuthorsTable) -> np.ndarray:
    """The (a2, a4, a5) that exp_gravity_real.csv's compensation u = C q̇ + D q̇ + g used, identified
    from that log itself (a1, a3 NaN: the law does not read them). That run's perturbation is not
    exp_main.m's n_r = 0.5 draw but n_r = 0.001 (a2 = 5.00008, not a_r's 3.70): the report's Fig. 1."""
    q, dq, u = table.q[:-1], table.dq[:-1], table.u[1:]
    s2, c1, c12 = np.sin(q[:, 1]), np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
    zero = np.zeros_like(s2)
    row1 = np.column_stack([-s2 * dq[:, 1] * dq[:, 0] - s2 * (dq[:, 0] + dq[:, 1]) * dq[:, 1], c1, c12])
    row2 = np.column_stack([s2 * dq[:, 0] ** 2, zero, c12])
    free = np.all(np.abs(u) < 5.0, axis=1)
    D = np.array(AuthorsArm().D)
    Phi = np.vstack([row1[free], row2[free]])
    rhs = np.concatenate([(u[:, 0] - D[0] * dq[:, 0])[free], (u[:, 1] - D[1] * dq[:, 1])[free]])
    x, *_ = np.linalg.lstsq(Phi, rhs, rcond=None)
    return np.array([np.nan, x[0], np.nan, x[1], x[2]])


def replay(source, *, mode: str = "free", spec: LogSpec | None = None) -> Replay:
    """The port on one of the authors' logs (a shipped name or a path), compared row by row.

    ``mode="free"``: the whole run from q = 0 at rest, every row compared with the log.
    ``mode="row"``: each iteration started from the logged row k (q, q̇, q̈, q_d, and e as the
    previous error), its result compared with row k + 1.
    ``spec``: the configuration, by default :func:`log_spec` of the file's name."""
    if mode not in ("free", "row"):
        raise ConfigError(f"mode: expected 'free' or 'row', got {mode!r}")
    spec = spec or log_spec(source)
    table = load_log(source)
    if spec.name == "exp_gravity_real":
        a_real = gravity_log_coefficients(table)
    else:
        a_real = _loop._a_real(spec.controller, spec.mismatch, Corrections(), None)
    s = _loop._setup(spec.controller, spec.experiment, spec.mismatch, spec.gains, AuthorsArm(), Corrections(),
                     a_real, spec.n_r)
    logged = table.matrix()
    if mode == "free":
        ours, _, _ = _loop.simulate(s, len(table))
        got = ours.matrix()
        diff = np.abs(got - logged)
    else:
        diff = np.zeros_like(logged)
        for k in range(len(table) - 1):
            q, dq, ddq, qd, err, u, _ = _loop._iterate(s, k + 1, table.q[k], table.dq[k], table.ddq[k],
                                                       table.qd[k], table.err[k])
            diff[k + 1] = np.abs(np.concatenate([q, dq, ddq, qd, err, u]) - logged[k + 1])
    per_row = diff[:, 0:2].max(axis=1)
    return Replay(spec, mode, float(per_row.max()), float(diff.max()), int(np.argmax(per_row)), len(table))

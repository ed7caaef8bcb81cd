"""Summary figures of a run: error, settling and effort, per controller; and the one definition
of each step-response figure (:func:`settling_time`, :func:`rise_time`, :func:`overshoot`) that
the runner, the reproduction table, the batch summaries and the LQR tuner share.

:func:`run_metrics` and the batch's streamed summaries (:class:`jointlab.sim.batch.SummaryRecorder`)
are built from the same pieces: :func:`row_error` and :func:`outside_band` per row, then
:func:`metrics_from_sums` from what those accumulate."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the loop and the batch import this module: no import back at run time
    from jointlab.sim.loop import Trajectory

#: Settling band on every joint's error [rad]: 1 mrad, and staying within it to the end.
SETTLING_BAND = 1e-3


@dataclass(frozen=True)
class RunMetrics:
    """rms_error: per joint [rad]; max_error, final_error: max over joints of |e| [rad];
    settling_time: :func:`settling_time` with :data:`SETTLING_BAND` on every joint [s] (NaN when
    it never settles or the run stopped early); effort: ∫‖tau_m‖² dt [N²·m²·s]; peak_torque: max |tau_m| [N·m];
    complete: whether the run reached its end; failure: how it stopped early (see
    Trajectory.failure_kind), "" when complete; saturated: per joint, the fraction of the rows
    where the drive limited the torque (empty on a plant without torque limits)."""

    rms_error: tuple[float, ...]
    max_error: float
    final_error: float
    settling_time: float
    effort: float
    peak_torque: float
    complete: bool
    failure: str = ""
    saturated: tuple[float, ...] = ()

    def row(self) -> dict[str, float | bool]:
        """Flat form for tables: rms_e1..rms_en, the scalars, then saturated1..n when limited."""
        out: dict[str, float | bool] = {f"rms_e{i + 1}": v for i, v in enumerate(self.rms_error)}
        d = asdict(self)
        d.pop("rms_error")
        sat = d.pop("saturated")
        out.update(d)
        out.update({f"saturated{i + 1}": v for i, v in enumerate(sat)})
        return out


def _rows(t: np.ndarray, error: np.ndarray, where: str) -> tuple[np.ndarray, np.ndarray]:
    """``t`` as (rows,) and ``error`` as (rows, n) float arrays, their row counts checked."""
    t = np.asarray(t, dtype=float)
    e = np.asarray(error, dtype=float)
    e = e[:, None] if e.ndim == 1 else e
    if t.ndim != 1 or e.ndim != 2 or e.shape[0] != t.shape[0]:
        raise ValueError(f"{where}: expected t (rows,) and error (rows,) or (rows, n), got {t.shape} and {np.shape(error)}")
    return t, e


def row_error(error: np.ndarray) -> np.ndarray:
    """max over joints of |e| for each row [units of ``error``]: (rows, n) -> (rows,), (B, n) -> (B,)."""
    return np.abs(error).max(axis=-1)


def outside_band(error: np.ndarray, band: float | np.ndarray = SETTLING_BAND) -> np.ndarray:
    """For each row, whether some joint's error is outside the band (``|e_i| > band_i``, or not
    finite): the test :func:`settling_time` applies, (rows, n) -> (rows,) bool."""
    return ~np.all(np.abs(error) <= band, axis=-1)


def settled_at(t: np.ndarray, last_outside: int, rows: int) -> float:
    """The settling time of a run of ``rows`` rows whose last row outside the band is ``last_outside``
    (−1: none): ``t[0]`` when it never left, NaN when its last row is outside, else the next row's time."""
    if rows == 0:
        return float("nan")
    if last_outside < 0:
        return float(t[0])
    return float(t[last_outside + 1]) if last_outside + 1 < rows else float("nan")


def metrics_from_sums(*, t: np.ndarray, rows: int, n: int, sum_e2: np.ndarray, max_error: float, final_error: float,
                      last_outside: int, sum_u2: float, peak_torque: float, complete: bool, failure: str,
                      saturated_rows: np.ndarray | None) -> RunMetrics:
    """The :class:`RunMetrics` of a run's first ``rows`` rows from what they accumulate: Σe² per joint,
    max and last :func:`row_error`, the last row :func:`outside_band`, Σ‖u‖², max |u|, and the rows
    saturated per joint (None without torque limits). ``t`` holds the run's times [s]; ``failure``
    its failure kind ("" when complete)."""
    if rows == 0:
        nan = float("nan")
        return RunMetrics((nan,) * n, nan, nan, nan, nan, nan, False, failure or "no_rows")
    dt = float(t[1] - t[0]) if rows > 1 else 0.0
    return RunMetrics(
        rms_error=tuple(float(v) for v in np.sqrt(np.asarray(sum_e2) / rows)),
        max_error=float(max_error),
        final_error=float(final_error),
        settling_time=settled_at(t, last_outside, rows) if complete else float("nan"),
        effort=float(sum_u2 * dt),
        peak_torque=float(peak_torque),
        complete=complete,
        failure=failure,
        saturated=() if saturated_rows is None else tuple(float(v) for v in np.asarray(saturated_rows) / rows),
    )


def settling_time(t: np.ndarray, error: np.ndarray, band: float | np.ndarray = SETTLING_BAND) -> float:
    """The first time after which the error stays within the band for the rest of the run.

    Parameters
    ----------
    t : array_like, shape (rows,)
        Sample times [s], increasing.
    error : array_like, shape (rows,) or (rows, n)
        The error of each sample, e.g. q_d − q [rad], one column per joint (as
        :attr:`jointlab.sim.loop.Trajectory.e`, or the rows a batch kept for one simulation).
    band : float or array_like, shape (n,)
        The half-width of the band [units of ``error``], one for every joint or one per joint.
        A sample is within it when ``|e_i| <= band_i`` on every joint; a sample that is not finite
        is outside.

    Returns
    -------
    float
        ``t[k]`` for the smallest k such that every sample from k to the end is within the band:
        the first sample of the final stay inside (so a sampled response that crosses into the band
        between two samples is placed at the later one, within one sample of the crossing). An error
        that leaves the band again starts the stay afresh; ``t[0]`` when it never leaves; NaN when
        the last sample is outside (it never settles) or there are no rows. Times are on ``t``'s
        axis: subtract ``t[0]`` for a time since the start.

    Notes
    -----
    Pass only the rows of a run that reached its end: on a run stopped early "the rest of the
    run" is not the horizon, and :func:`run_metrics` reports NaN for it.
    """
    t, e = _rows(t, error, "settling_time")
    outside = np.flatnonzero(outside_band(e, band))
    return settled_at(t, int(outside[-1]) if outside.size else -1, t.size)


def rise_time(t: np.ndarray, error: np.ndarray, fraction: float = 0.9) -> float:
    """The first time at which the response has covered ``fraction`` of the initial error.

    Parameters
    ----------
    t : array_like, shape (rows,)
        Sample times [s], increasing.
    error : array_like, shape (rows,) or (rows, n)
        The error of each sample, e.g. q_d − q [rad], one column per joint.
    fraction : float
        How much of the initial error must be gone, in (0, 1]: 0.9 is the 0-90 % rise time.

    Returns
    -------
    float
        ``t[k]`` for the first sample at which every ``|e_i|`` is at most ``(1 − fraction)·max_i
        |e_i(t[0])|`` (later excursions do not count: see :func:`settling_time`); NaN if no sample
        gets there.
    """
    t, e = _rows(t, error, "rise_time")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"rise_time: expected a fraction in (0, 1], got {fraction!r}")
    if t.size == 0:
        return float("nan")
    limit = (1.0 - fraction) * np.abs(e[0]).max()
    reached = np.flatnonzero(np.all(np.abs(e) <= limit, axis=1))
    return float(t[reached[0]]) if reached.size else float("nan")


def overshoot(error: np.ndarray, direction: np.ndarray | None = None) -> np.ndarray:
    """Per joint, how far the response went past its target [units of ``error``], >= 0.

    Parameters
    ----------
    error : array_like, shape (rows,) or (rows, n)
        The error of each sample, target minus response (e.g. q_d − q [rad]).
    direction : array_like, shape (n,), optional
        The sign of the approach: the sign of the step, target − start. Defaults to the sign of
        the first row of ``error`` (a joint that starts on target has no direction and no
        overshoot).

    Returns
    -------
    numpy.ndarray, shape (n,)
        ``max(0, max_t(−sign·e))``: the largest excursion beyond the target on the far side from the
        start; 0 for a response that never crosses it. Divide by ``|target − start|`` for the
        fraction of the step (for a second-order step response, exp(−ζπ/√(1−ζ²))). A non-finite
        sample makes it NaN.
    """
    e = np.asarray(error, dtype=float)
    e = e[:, None] if e.ndim == 1 else e
    sign = np.sign(e[0]) if direction is None else np.sign(np.asarray(direction, dtype=float))
    return np.maximum((-e * sign).max(axis=0), 0.0) + 0.0  # + 0.0: no signed zero


def run_metrics(traj: Trajectory) -> RunMetrics:
    """The metrics of a logged run (:func:`metrics_from_sums` of its rows)."""
    e, rows = traj.e, traj.t.size
    if rows == 0:
        return metrics_from_sums(t=traj.t, rows=0, n=traj.n, sum_e2=np.zeros(traj.n), max_error=0.0, final_error=0.0,
                                 last_outside=-1, sum_u2=0.0, peak_torque=0.0, complete=False,
                                 failure=traj.failure_kind or "", saturated_rows=None)
    errors = row_error(e)
    outside = np.flatnonzero(outside_band(e))
    return metrics_from_sums(
        t=traj.t, rows=rows, n=traj.n, sum_e2=np.sum(e**2, axis=0), max_error=errors.max(), final_error=errors[-1],
        last_outside=int(outside[-1]) if outside.size else -1, sum_u2=np.sum(traj.u**2), peak_torque=np.abs(traj.u).max(),
        complete=traj.complete, failure=traj.failure_kind or "",
        saturated_rows=None if traj.saturated is None else traj.saturated.sum(axis=0),
    )

"""Whether a run was stable, from the decay or growth of its error and speed envelope.

``complete`` is not enough: just past pd's delay, period and gain edges the runs settle into a
bounded oscillation (a limit cycle: the linear loop's growing mode is caught by the arm's
nonlinearity, gravity's sine and the Coriolis terms) and report ``complete = true``. Such a run
is NOT stable: it never comes to rest, its amplitude is a property of the nonlinearity rather
than of the loop, and the slightest change (a payload, a larger start) can tip it into
divergence. :func:`stability` therefore asks for the envelope to *decay*, not merely to stay
bounded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from jointlab.errors import ConfigError

#: Amplitudes below these count as at rest: error deviation [rad], speed [rad/s].
ERROR_FLOOR, SPEED_FLOOR = 1e-6, 1e-5
#: The envelope must lose at least this fraction of its amplitude over the analysis window.
MIN_DECAY = 0.1
#: Segments the analysis window is cut into (at least; each spans at least two oscillations).
SEGMENTS = 8

KINDS = ("settled", "decaying", "sustained", "growing", "diverged")


@dataclass(frozen=True)
class Stability:
    """The verdict on one run.

    Attributes:
        stable: True for a run that settles ("settled" or "decaying"), False for a sustained
            oscillation, a growth or a divergence.
        kind: one of :data:`KINDS`: "settled" (the envelope is below the floors at the end),
            "decaying" (it decays by at least ``min_decay`` over the window), "sustained" (bounded,
            neither decaying nor growing: a limit cycle or persistent fluctuation), "growing", or
            "diverged" (not complete, or not finite).
        rate: the envelope's exponential rate [1/s] (negative: decay), NaN when settled from
            the start of the window. rate_per_period: rate·dt (ln of the growth factor per
            control period, comparable with ln of the linear loop's spectral radius).
        growth_per_period: exp(rate·dt), the envelope's factor per period.
        amplitude: the envelope at the end of the window (RMS of the error deviation [rad] and
            of the speed [rad/s] over the last segment).
        window: (start, end) of the analysis window [s].
    """

    stable: bool
    kind: str
    rate: float
    rate_per_period: float
    growth_per_period: float
    amplitude: tuple[float, float]
    window: tuple[float, float]


def _segment_length(x: np.ndarray, minimum: int) -> int:
    """Samples per segment: about the window/SEGMENTS, in whole periods of the dominant oscillation
    (from the mean crossings of the largest channel), at least two of them unless the window holds
    fewer than three segments of two."""
    size = x.shape[0]
    dev = x - x.mean(axis=0)
    col = int(np.argmax(np.ptp(dev, axis=0))) if dev.size else 0
    s = np.signbit(dev[:, col])
    where = np.flatnonzero(s[1:] != s[:-1])
    crossings = where.size
    length = max(minimum, size // SEGMENTS)
    if crossings >= 3:
        period = 2.0 * (where[-1] - where[0]) / (crossings - 1)  # mean spacing of the crossings
        k = max(2, int(round(length / period)))
        while k > 1 and size // int(round(k * period)) < 3:
            k -= 1
        length = max(minimum, int(round(k * period)))
    return length


def _crossings(x: np.ndarray) -> int:
    """Mean crossings of the channel that moves most in ``x`` (N, m)."""
    if x.size == 0:
        return 0
    dev = x - x.mean(axis=0)
    s = np.signbit(dev[:, int(np.argmax(np.ptp(dev, axis=0)))])
    return int(np.count_nonzero(s[1:] != s[:-1]))


def _rate(t: np.ndarray, env: np.ndarray, floor: float, *, tail_too: bool = True) -> float | None:
    """Least-squares slope of ln(envelope) [1/s] over the samples above the floor, or that of the
    last third of them when larger (only with ``tail_too``: a window holding at least one whole
    oscillation). None when fewer than eight samples are above."""
    keep = env > floor
    if np.count_nonzero(keep) < 8:
        return None
    tt, la = t[keep], np.log(env[keep])
    slope = float(np.polyfit(tt, la, 1)[0])
    tail = tt >= tt[0] + (2.0 / 3.0) * (tt[-1] - tt[0])
    if tail_too and np.count_nonzero(tail) >= 8:
        slope = max(slope, float(np.polyfit(tt[tail], la[tail], 1)[0]))
    return slope


def stability(t, e, dq, *, dt: float, dqd=None, complete: bool = True, transient: float = 0.5,
              error_floor: float = ERROR_FLOOR, speed_floor: float = SPEED_FLOOR,
              min_decay: float = MIN_DECAY, excursion: float | None = None) -> Stability:
    """Classify a run from its error e = q_d − q [rad] and speed q̇ [rad/s] (each (N, n)).

    The window is the run after its first ``transient`` fraction; it should hold at least two
    periods of the slowest oscillation. On it the envelope is, sample by sample,
    sqrt(ω²|e − e*|² + |q̇|²): e* the error's mean over whole periods at the end (so a constant
    offset, pd's gravity offset, is rest, not motion), q̇ the speed (q̇ − q̇_d when ``dqd`` is given,
    for tracking) and ω the dominant frequency (RMS speed over RMS deviation), which makes the
    envelope of one mode nearly constant over its cycle. The rate is the least-squares slope of
    ln(envelope) over the window, or over its last third when larger (an envelope whose decay
    stops, approaching a limit cycle, is judged by where it ends up) and the window holds a whole
    oscillation (three mean crossings) or a speed that did not fall from its first third to
    its last (a slow approach seen turning at its overshoot is judged over the whole window).

    Stable means: complete and finite, and either both envelopes end below their floors
    (``error_floor`` [rad], ``speed_floor`` [rad/s]: at rest) or the envelope decays by at least
    ``min_decay`` (a fraction) over the window. A bounded oscillation that neither decays nor
    grows ("sustained") is not stable (see the module docstring); a rate above
    ln(1/(1 − min_decay)) over the window is "growing", and so is a run whose speed envelope ends
    larger than it was over the run's first segment (by more than 1/(1 − min_decay)) (a small start that swelled into a large
    nonlinear motion, whose late envelope may decay for a while without coming to rest).

    With ``excursion`` (a factor), a run whose error strays from where it ends (e*) farther than
    ``excursion`` times its start's distance from there (at least ``error_floor``) is "growing" too:
    a small start that swelled out of the linear region and calmed down again (pp_dr's measured-q̈
    loop past its cutoff bursts into large motions that calm down before growing again).

    The verdict is meant for regulation, where a stable loop comes to rest. A stable tracking
    loop keeps a forced error that follows the reference (a sampled law's lag, a model's
    mismatch): pass ``dqd`` and floors at the error the task tolerates, or that forced error is
    judged as motion ("sustained").

    Args:
        t: times [s], (N,). e, dq: (N, n) or (N,). dt: the control period [s] (for the rate per
            period). dqd: the reference speed [rad/s], optional. complete: the run's own flag.
    """
    try:
        t, e, dq = (np.asarray(a, dtype=float) for a in (t, e, dq))
        dqd = None if dqd is None else np.asarray(dqd, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError("stability: expected numeric arrays t (N,), e and dq (N, n)") from None
    e = e[:, None] if e.ndim == 1 else e
    dq = dq[:, None] if dq.ndim == 1 else dq
    if t.ndim != 1 or e.shape[0] != t.size or dq.shape[0] != t.size:
        raise ConfigError(f"stability: expected t (N,) and e, dq with N rows, got {t.shape}, {e.shape}, {dq.shape}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ConfigError(f"stability: dt: expected a control period > 0 s, got {dt!r}")
    if not 0.0 <= transient < 1.0:
        raise ConfigError(f"stability: transient: expected a fraction in [0, 1), got {transient!r}")
    if not 0.0 < min_decay < 1.0:
        raise ConfigError(f"stability: min_decay: expected a fraction in (0, 1), got {min_decay!r}")
    if dqd is not None:
        if dqd.size != dq.size:
            raise ConfigError(f"stability: dqd: expected the shape of dq {dq.shape}, got {dqd.shape}")
        dq = dq - dqd.reshape(dq.shape)
    nan = float("nan")
    finite = bool(np.all(np.isfinite(e)) and np.all(np.isfinite(dq)))
    if finite and complete and t.size < 8:
        raise ConfigError(f"stability: expected a run of at least 8 samples, got {t.size}")
    if not finite or not complete:
        good = np.isfinite(e).all(axis=1) & np.isfinite(dq).all(axis=1)
        end = int(np.argmin(good)) if not good.all() else t.size
        rate = nan
        if end >= 16:  # the growth up to the stop, from the speed's envelope
            sub = np.abs(dq[:end]).max(axis=1)
            half = end // 2
            a0, a1 = float(sub[:half].max()), float(sub[half:end].max())
            if a0 > 0 and a1 > 0:
                rate = math.log(a1 / a0) / (t[end - 1] - t[0]) * 2.0
        span = (float(t[0]), float(t[-1])) if t.size else (nan, nan)
        return Stability(False, "diverged", rate, rate * dt, math.exp(rate * dt) if math.isfinite(rate) else nan,
                         (nan, nan), span)
    t0 = t[0] + transient * (t[-1] - t[0])
    w = t >= t0
    tw, ew, vw = t[w], e[w], dq[w]
    length = min(_segment_length(np.hstack([ew, vw]), minimum=4), tw.size)
    centre = ew[-length:].mean(axis=0)  # the rest value: the mean over whole periods at the end
    x = ew - centre
    window = (float(tw[0]), float(tw[-1]))
    amplitude = (float(np.sqrt((x[-length:] ** 2).mean())), float(np.sqrt((vw[-length:] ** 2).mean())))
    # the envelope, sample by sample: sqrt(ω²|e − e*|² + |q̇|²) with ω the dominant frequency
    # (RMS speed over RMS deviation), nearly constant over one cycle of a single mode
    mx, mv = float((x ** 2).mean()), float((vw ** 2).mean())
    omega2 = mv / mx if mx > 0 else 0.0
    env = np.sqrt(omega2 * (x ** 2).sum(axis=1) + (vw ** 2).sum(axis=1))
    floor = math.sqrt(omega2 * error_floor ** 2 + speed_floor ** 2)
    # the last third judges an envelope that stops decaying (a limit cycle), over a whole
    # oscillation in the window; without one, only when the speed has not fallen from the
    # window's first third to its last: a slow approach (pd's 2 s regulation turning at its
    # overshoot) is judged by the slope over the whole window
    speed = np.sqrt((vw ** 2).sum(axis=1))
    third = max(1, speed.size // 3)
    fell = float(speed[-third:].max()) < float(speed[:third].max())
    rate = _rate(tw, env, floor, tail_too=_crossings(np.hstack([ew, vw])) >= 3 or not fell)
    rates = [] if rate is None else [rate]
    rate = nan if rate is None else rate
    at_rest = amplitude[0] <= error_floor and amplitude[1] <= speed_floor
    # the speed envelope over the run's first stretch (transient included): a run that ends
    # moving faster than it started has grown, whatever its late envelope does
    first = dq[: min(length, dq.shape[0])]
    grew = amplitude[1] > max(float(np.sqrt((first ** 2).mean())) / (1.0 - min_decay), speed_floor)
    span = max(window[1] - window[0], dt)
    decay = math.log(1.0 - min_decay) / span  # the slowest decay that counts [1/s], negative
    if at_rest and (not rates or rate <= 0.0 or env.max() <= floor):
        kind = "settled"
    elif rates and rate <= decay and not grew:
        kind = "decaying"
    elif grew or (rates and rate >= -decay):
        kind = "growing"
    else:
        kind = "sustained"
    if excursion is not None and kind in ("settled", "decaying"):
        # the error's largest distance from where the run ends, against where it started
        dev = np.abs(e - centre).max(axis=1)
        if float(dev.max()) > excursion * max(float(dev[0]), error_floor):
            kind = "growing"  # a small start that swelled out of the linear region, then calmed
    per = rate * dt if math.isfinite(rate) else nan
    return Stability(kind in ("settled", "decaying"), kind, rate, per, math.exp(per) if math.isfinite(per) else nan,
                     amplitude, window)


def stability_of(trajectory, **options) -> Stability:
    """:func:`stability` of a :class:`~jointlab.sim.loop.Trajectory`: its t, e, q̇ and q̇_d (so a
    tracking run is judged on its speed error), its ``complete`` flag, and dt from its times.
    ``options`` are :func:`stability`'s (transient, floors, min_decay)."""
    t = np.asarray(trajectory.t, dtype=float)
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    return stability(t, trajectory.e, trajectory.dq, dt=dt, dqd=trajectory.dqd, complete=trajectory.complete, **options)


#: A regulation run straying from where it ends more than this many times its start's distance
#: from there is not stable (:func:`run_verdict`; the ``excursion`` of :func:`stability`).
EXCURSION = 10.0

#: Floors of a run whose reference moves (tracking), for :func:`run_verdict`: the settling band
#: on the error [rad] (jointlab.sim.metrics.SETTLING_BAND) and 0.05 rad/s on the speed error, so a
#: sampled law's forced tracking error (fbl on the report's eq. 27: 0.1 mrad) is rest, not motion.
TRACKING_FLOORS = (1e-3, 0.05)


def run_verdict(trajectory) -> dict:
    """The ``stable`` column of a run's summary and its record in the run's JSON: ``stable``, the
    ``kind`` and the envelope's ``rate`` [1/s], ``rate_per_period`` and ``growth_per_period`` of
    :func:`stability_of` (default floors for regulation; :data:`TRACKING_FLOORS` when the
    reference moves; for regulation also the ``excursion`` test with :data:`EXCURSION`). Never raises: a run too short to judge is not stable, kind "too_short"."""
    dqd = np.asarray(trajectory.dqd, dtype=float)
    moving = dqd.size > 0 and bool(np.any(np.abs(dqd) > 0))
    floors = dict(zip(("error_floor", "speed_floor"), TRACKING_FLOORS)) if moving else {"excursion": EXCURSION}
    try:
        v = stability_of(trajectory, **floors)
    except ConfigError:
        nan = float("nan")
        return {"stable": False, "kind": "too_short", "rate": nan, "rate_per_period": nan, "growth_per_period": nan}
    return {"stable": v.stable, "kind": v.kind, "rate": v.rate, "rate_per_period": v.rate_per_period,
            "growth_per_period": v.growth_per_period}

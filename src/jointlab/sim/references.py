"""Joint-space references q_d(t) with exact derivatives, sampled on a whole time grid at once.

Every reference is a frozen dataclass with ``n`` joints and ``sample(t) -> ReferenceSamples``,
vectorized over the time grid ``t`` [s] (precompute once per run, index per step); ``at(t)`` is a
single-time convenience. Positions are [rad], velocities [rad/s], accelerations [rad/s²].
"""

from __future__ import annotations

import abc
import math
from dataclasses import KW_ONLY, dataclass
from typing import Any, Literal

import numpy as np

from jointlab import checks
from jointlab.errors import ConfigError
from jointlab.arm.params import ArmParams


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def _number(name: str, value: Any, *, positive: bool = False, nonnegative: bool = False) -> float:
    return checks.number(name, value, gt=0 if positive else None, ge=0 if nonnegative else None)


_vector = checks.vector


@dataclass(frozen=True, eq=False)
class ReferenceSamples:
    """A reference sampled on a time grid.

    Attributes:
        t: (N,) times [s].
        q: (N, n) positions [rad]. dq: (N, n) velocities [rad/s]. ddq: (N, n) accelerations [rad/s²].
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray

    def __post_init__(self) -> None:
        for name in ("t", "q", "dq", "ddq"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        shape = (self.t.size, self.q.shape[1] if self.q.ndim == 2 else -1)
        if self.t.ndim != 1 or any(getattr(self, k).shape != shape for k in ("q", "dq", "ddq")):
            raise ConfigError(f"ReferenceSamples: expected t (N,) and q, dq, ddq (N, n), got t {self.t.shape}, "
                              f"q {self.q.shape}, dq {self.dq.shape}, ddq {self.ddq.shape}")

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])


def _times(t: Any) -> np.ndarray:
    arr = np.atleast_1d(checks.array("t", t, what="times in s"))
    if arr.ndim != 1:
        checks.refuse("t", "a 1-D time grid", f"shape {arr.shape}", show=False)
    return arr


class Reference(abc.ABC):
    """A joint-space reference q_d(t) of ``n`` joints (subclasses are frozen dataclasses)."""

    @property
    @abc.abstractmethod
    def n(self) -> int:
        """Number of joints."""

    @abc.abstractmethod
    def _evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, dq, ddq), each (N, n), at the 1-D times ``t``."""

    def sample(self, t: Any) -> ReferenceSamples:
        """q_d, q̇_d, q̈_d at every time of ``t`` [s] (vectorized, exact derivatives)."""
        t = _times(t)
        q, dq, ddq = self._evaluate(t)
        return ReferenceSamples(t=t, q=q, dq=dq, ddq=ddq)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q [rad], dq [rad/s], ddq [rad/s²]), each (n,), at one time ``t`` [s]."""
        s = self.sample(_number("t", t))
        return s.q[0].copy(), s.dq[0].copy(), s.ddq[0].copy()


# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Constant(Reference):
    """Regulation to a fixed pose ``q_d`` [rad]: q̇_d = q̈_d = 0."""

    q_d: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "q_d", _vector("q_d", self.q_d))

    @property
    def n(self) -> int:
        return len(self.q_d)

    def _evaluate(self, t):
        q = np.broadcast_to(np.asarray(self.q_d), (t.size, self.n)).copy()
        return q, np.zeros_like(q), np.zeros_like(q)


@dataclass(frozen=True)
class Sinusoid(Reference):
    """Per joint, q = offset + amplitude·sin(omega·t + phase).

    Attributes (one value per joint):
        offset [rad], amplitude [rad], omega [rad/s], phase [rad].
    """

    offset: tuple[float, ...]
    amplitude: tuple[float, ...]
    omega: tuple[float, ...]
    phase: tuple[float, ...]

    def __post_init__(self) -> None:
        offset = _vector("offset", self.offset)
        n = len(offset)
        for name, value in (
            ("offset", offset),
            ("amplitude", _vector("amplitude", self.amplitude, n)),
            ("omega", _vector("omega", self.omega, n)),
            ("phase", _vector("phase", self.phase, n)),
        ):
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        return len(self.offset)

    def _evaluate(self, t):
        a, w = np.asarray(self.amplitude), np.asarray(self.omega)
        arg = np.outer(t, w) + np.asarray(self.phase)
        s, c = np.sin(arg), np.cos(arg)
        return np.asarray(self.offset) + a * s, a * w * c, -a * w**2 * s


def report_eq27(q0: Any = (0.0, 0.0)) -> Sinusoid:
    """The report's tracking reference (eq. 27), in SI, starting at q_d(0) = ``q0`` [rad].

    Eq. 27 prints q̇_d1 = (1/100)·cos(i/100), q̇_d2 = −(1/50)·sin(i/50), with i the step in
    milliseconds and velocities in rad/ms. With t = i·10⁻³ s (i/100 = 10 t, i/50 = 20 t) and
    1 rad/ms = 1000 rad/s:

        q̇_d1 = 10 cos(10 t),   q̇_d2 = −20 sin(20 t)                  [rad/s]
        q_d1 = q0_1 + sin(10 t), q_d2 = q0_2 + cos(20 t) − 1          [rad]
        q̈_d1 = −100 sin(10 t),  q̈_d2 = −400 cos(20 t)                [rad/s²]

    i.e. offset (q0_1, q0_2 − 1), amplitude (1, 1), omega (10, 20), phase (0, π/2). (The report
    integrates q̇_d step by step; the exact integral here differs from that sum by O(dt).)
    """
    q0 = _vector("q0", q0, 2)
    return Sinusoid(offset=(q0[0], q0[1] - 1.0), amplitude=(1.0, 1.0), omega=(10.0, 20.0), phase=(0.0, math.pi / 2))


@dataclass(frozen=True)
class Quintic(Reference):
    """Minimum-jerk point-to-point motion: q_start until t_start, q_goal from t_start + duration.

    q = q_start + (q_goal − q_start)·(10τ³ − 15τ⁴ + 6τ⁵), τ = (t − t_start)/duration clipped to
    [0, 1]; velocity and acceleration are zero at both ends and outside the motion.

    Attributes:
        q_start, q_goal: poses [rad]. duration: motion time [s], > 0. t_start: start time [s].
    """

    q_start: tuple[float, ...]
    q_goal: tuple[float, ...]
    duration: float
    _: KW_ONLY
    t_start: float = 0.0

    def __post_init__(self) -> None:
        q_start = _vector("q_start", self.q_start)
        object.__setattr__(self, "q_start", q_start)
        object.__setattr__(self, "q_goal", _vector("q_goal", self.q_goal, len(q_start)))
        object.__setattr__(self, "duration", _number("duration", self.duration, positive=True))
        object.__setattr__(self, "t_start", _number("t_start", self.t_start))

    @property
    def n(self) -> int:
        return len(self.q_start)

    def _evaluate(self, t):
        T = self.duration
        tau = np.clip((t - self.t_start) / T, 0.0, 1.0)[:, None]
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        ds = 30 * tau**2 * (1 - tau) ** 2
        dds = 60 * tau * (1 - tau) * (1 - 2 * tau)
        delta = np.asarray(self.q_goal) - np.asarray(self.q_start)
        return np.asarray(self.q_start) + delta * s, delta * ds / T, delta * dds / T**2


@dataclass(frozen=True)
class CartesianCircle(Reference):
    """The tip (x, z) runs a circle in the arm's plane; joints follow by inverse kinematics.

    p(t) = center + radius·(cos θ, sin θ), θ = phase + 2π t / period (counter-clockwise seen with
    x right and z up). For the 2R arm the closed-form IK is used, with q̇ = J⁻¹ṗ and
    q̈ = J⁻¹(p̈ − J̇q̇); the elbow branch is kept along the whole circle and q1 is continuous
    (it winds by 2π per lap when the circle encloses the base).

    Attributes:
        params: the arm (its lengths); n must be 2.
        center: (x, z) [m] in the arm's base frame. radius [m] > 0. period: time per lap [s] > 0.
        q_guess: optional (n,) pose [rad]: pick the elbow branch nearest to it at t = 0 (give
            either this or ``elbow``).
        elbow: "up" (q2 < 0: the elbow lies counter-clockwise of the base–tip line, above it
            when the arm reaches along +x) or "down" (q2 > 0). Default "up".
        phase: start angle θ(0) on the circle [rad].
        margin: keep |p| at least this far [m] inside the reachable annulus
            |l1 − l2| < |p| < l1 + l2, away from the stretched and folded singularities;
            default 1 % of l1 + l2.
    """

    params: ArmParams
    center: tuple[float, ...]
    radius: float
    period: float
    _: KW_ONLY
    q_guess: tuple[float, ...] | None = None
    elbow: Literal["up", "down"] | None = None
    phase: float = 0.0
    margin: float | None = None

    def __post_init__(self) -> None:
        checks.instance("params", self.params, ArmParams)
        if self.params.n != 2:
            raise ConfigError(
                f"params: CartesianCircle needs n = 2 joints (closed-form 2R inverse kinematics), "
                f"got an arm with n = {self.params.n}"
            )
        center = _vector("center", self.center, 2)
        radius = _number("radius", self.radius, positive=True)
        period = _number("period", self.period, positive=True)
        phase = _number("phase", self.phase)
        l1, l2 = self.params.lengths
        margin = 0.01 * (l1 + l2) if self.margin is None else _number("margin", self.margin, positive=True)
        if self.elbow is not None:
            checks.choice("elbow", self.elbow, ("up", "down"), expected="'up' or 'down'")
        if self.q_guess is not None and self.elbow is not None:
            raise ConfigError(f"q_guess, elbow: expected one way to choose the branch, got both "
                              f"(q_guess={self.q_guess!r}, elbow={self.elbow!r})")
        c = math.hypot(*center)
        near, far = abs(c - radius), c + radius
        inner, outer = abs(l1 - l2) + margin, l1 + l2 - margin
        if near < inner or far > outer:
            raise ConfigError(
                f"center, radius: the circle center={center}, radius={radius!r} spans |p| from {near:.6g} to "
                f"{far:.6g} m; expected it inside {inner:.6g}..{outer:.6g} m (reachable annulus "
                f"|l1 − l2| .. l1 + l2 less a margin of {margin:.3g} m)"
            )
        for name, value in (("center", center), ("radius", radius), ("period", period), ("phase", phase),
                            ("margin", margin)):
            object.__setattr__(self, name, value)
        if self.q_guess is not None:
            guess = _vector("q_guess", self.q_guess, 2)
            object.__setattr__(self, "q_guess", guess)
            best = min(("up", "down"), key=lambda e: _angle_distance(self._ik(np.zeros(1), e)[0][0], guess))
            object.__setattr__(self, "elbow", best)
        elif self.elbow is None:
            object.__setattr__(self, "elbow", "up")

    @property
    def n(self) -> int:
        return 2

    def tip(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tip position, velocity, acceleration (x, z) [m, m/s, m/s²], each (N, 2)."""
        t = _times(t)
        w = 2 * math.pi / self.period
        th = self.phase + w * t
        u = np.stack([np.cos(th), np.sin(th)], axis=1)
        v = np.stack([-np.sin(th), np.cos(th)], axis=1)
        return np.asarray(self.center) + self.radius * u, self.radius * w * v, -self.radius * w**2 * u

    def _ik(self, t: np.ndarray, elbow: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        l1, l2 = self.params.lengths
        p, dp, ddp = self.tip(t)
        w = 2 * math.pi / self.period
        th = self.phase + w * t
        cx, cz = self.center
        # Continuous polar angle of p: relative to the center's direction when the base lies
        # outside the circle, else relative to θ (which winds); the atan2 argument then has a
        # positive real part and never crosses its branch cut.
        if math.hypot(cx, cz) > self.radius:
            ref = math.atan2(cz, cx)
        else:
            ref = th
        cr, sr = np.cos(ref), np.sin(ref)
        phi = ref + np.arctan2(p[:, 1] * cr - p[:, 0] * sr, p[:, 0] * cr + p[:, 1] * sr)
        r2 = np.sum(p**2, axis=1)
        c2 = np.clip((r2 - l1**2 - l2**2) / (2 * l1 * l2), -1.0, 1.0)
        q2 = np.arccos(c2) * (-1.0 if elbow == "up" else 1.0)
        q1 = phi - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        q = np.stack([q1, q2], axis=1)
        s1, c1 = np.sin(q1), np.cos(q1)
        s12, c12 = np.sin(q1 + q2), np.cos(q1 + q2)
        # J = [[-l1 s1 - l2 s12, -l2 s12], [l1 c1 + l2 c12, l2 c12]], det = l1 l2 sin q2.
        j11, j12 = -l1 * s1 - l2 * s12, -l2 * s12
        j21, j22 = l1 * c1 + l2 * c12, l2 * c12
        det = l1 * l2 * np.sin(q2)

        def solve(b: np.ndarray) -> np.ndarray:
            return np.stack([(j22 * b[:, 0] - j12 * b[:, 1]) / det, (-j21 * b[:, 0] + j11 * b[:, 1]) / det], axis=1)

        dq = solve(dp)
        w1, w12 = dq[:, 0], dq[:, 0] + dq[:, 1]
        jdot_dq = np.stack(
            [-l1 * c1 * w1**2 - l2 * c12 * w12**2, -l1 * s1 * w1**2 - l2 * s12 * w12**2], axis=1
        )
        ddq = solve(ddp - jdot_dq)
        return q, dq, ddq

    def _evaluate(self, t):
        return self._ik(t, self.elbow)


def _angle_distance(q: np.ndarray, guess: tuple[float, ...]) -> float:
    d = (np.asarray(q) - np.asarray(guess) + math.pi) % (2 * math.pi) - math.pi
    return float(np.linalg.norm(d))


__all__ = [
    "CartesianCircle",
    "Constant",
    "Quintic",
    "Reference",
    "ReferenceSamples",
    "Sinusoid",
    "report_eq27",
]

"""The decentralized motor-side linear model of an n-joint arm, and its gain design.

Each joint is seen from its motor as an independent inertia with viscous friction (the report's
eq. 11-16, corrected), the coupling, Coriolis and gravity terms lumped into a disturbance d:

    M_m q̈_m + F_m q̇_m = u,   u = τ_m − d,
    M_m = J_m + K_r⁻¹ M̄ K_r⁻¹,   F_m = K_r⁻¹ F_v K_r⁻¹,

with state x = (q_m, q̇_m) = (K_r q, K_r q̇) [rad, rad/s] on the motor side, so

    A = [[0, I], [0, −M_m⁻¹ F_m]],   B = [[0], [+M_m⁻¹]].

Two report errata are corrected here: the report prints B = [0; −M_m⁻¹] (eq. 15), but eq. 13
gives +M_m⁻¹; and it writes M_m = K_r⁻¹ M̄ K_r⁻¹ without the rotor inertia J_m its glossary
defines. M̄ is the constant diagonal of the *link* inertia (no armature): by default its exact
average over the joint angles, :func:`mean_link_inertia_diagonal`.

Gains come from python-control (``place``, ``acker``, ``lqr``, ``dlqr``, ``c2d``), imported inside the
functions that use it, since it takes seconds to import, and called through the design cache
(:mod:`jointlab.control.cache`): a design made before with the same inputs and libraries is read
back bit for bit without importing python-control. The calls are wrapped so that every bad
input is a :class:`~jointlab.errors.ConfigError` saying what was expected, and every result is a
named record (:class:`PlaceDesign`, :class:`LqrDesign`). Continuous designs are checked against the
sample period they will run at (:class:`SamplingWarning`, :func:`sampled_closed_loop_poles`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointlab import checks
from jointlab.errors import ConfigError
from jointlab.arm.params import ArmParams, DriveParams
from jointlab.control.cache import cached

#: A continuous-time closed-loop pole s is flagged when |s|·dt exceeds this [rad per sample].
#: Sampling itself puts the Nyquist limit at |s|·dt = π, but a zero-order hold delays the input by
#: dt/2 on average, a phase lag of ω·dt/2 at frequency ω: at |s|·dt = 0.5 that is already ~14°,
#: and the loop gains designed for an ideal continuous plant lose much of their margin. Measured
#: on the default 2R arm at dt = 1 ms, four fast poles placed together go unstable when sampled
#: near |s| ≈ 980 1/s (|s|·dt ≈ 1), a lone fast real pole near |s| ≈ 1970 1/s (≈ 2, the forward-
#: Euler limit); 0.5 leaves a factor of 2 before the first of these.
SAMPLING_LIMIT = 0.5

#: Default control period [s]: the plant's 1 ms step.
DEFAULT_DT = 1e-3


class SamplingWarning(UserWarning):
    """A continuous-time design has a pole too fast for the sample period it will run at."""


# ---------------------------------------------------------------------------------------------
# The linear model
# ---------------------------------------------------------------------------------------------
def _frozen(a: Any, dtype: type = float) -> np.ndarray:
    out = np.array(a, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class JointSpaceLinearModel:
    """ẋ = A x + B u for x = (q_m, q̇_m) [rad, rad/s] (motor side), u = τ_m − d [N·m].

    Attributes:
        A: (2n, 2n) state matrix [[0, I], [0, −M_m⁻¹F_m]].
        B: (2n, n) input matrix [[0], [M_m⁻¹]] [1/(kg·m²)].
        M_m: (n, n) motor-side inertia J_m + K_r⁻¹ M̄ K_r⁻¹ [kg·m²].
        F_m: (n, n) motor-side viscous friction K_r⁻¹ F_v K_r⁻¹ [N·m·s/rad].
        gear_ratios: (n,) K_r, to map joint-side quantities: q_m = K_r q.
    """

    A: np.ndarray
    B: np.ndarray
    M_m: np.ndarray
    F_m: np.ndarray
    gear_ratios: np.ndarray

    def __post_init__(self) -> None:
        n = np.size(self.gear_ratios)
        expected = {"A": (2 * n, 2 * n), "B": (2 * n, n), "M_m": (n, n), "F_m": (n, n), "gear_ratios": (n,)}
        for name, shape in expected.items():
            value = checks.array(name, getattr(self, name), shape=shape, shape_note=f" for n = {n} joints")
            object.__setattr__(self, name, _frozen(value))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.gear_ratios.size)

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(A_d, B_d) of the zero-order-hold discretization at period ``dt`` [s] (``control.c2d``)."""
        dt = _check_dt(dt)

        def c2d() -> dict[str, np.ndarray]:
            import control  # python-control: imported on use (seconds to import), on a cache miss

            sysd = control.c2d(control.ss(self.A, self.B, np.eye(2 * self.n), 0), dt, "zoh")
            return {"A_d": np.asarray(sysd.A, dtype=float), "B_d": np.asarray(sysd.B, dtype=float)}

        out = cached("c2d_zoh", {"A": self.A, "B": self.B, "dt": np.float64(dt)}, c2d, outputs=("A_d", "B_d"))
        return out["A_d"], out["B_d"]


def mean_link_inertia_diagonal(params: ArmParams) -> np.ndarray:
    """M̄: the average over joint angles of the link inertia's diagonal M_ii(q) [kg·m²], shape (n,).

    For a planar chain, M_ii(q) = Σ_{k≥i} [I_k + m_k |p_k − o_i|²], with o_i joint i and p_k the
    COM of link k. The cross terms of |p_k − o_i|² are cosines of relative joint angles, which
    average to zero, so exactly

        M̄_i = Σ_{k≥i} [I_k + m_k (d_k² + Σ_{j=i}^{k−1} l_j²)].

    For the 2R arm this is (a1, a3) of the report's appendix. The armature K_r²J_m is not included
    (it enters the motor-side model as J_m).
    """
    checks.instance("params", params, ArmParams)
    m = np.asarray(params.masses)
    length = np.asarray(params.lengths)
    d = np.asarray(params.com_offsets)
    inertia = np.asarray(params.inertias)
    n = params.n
    out = np.zeros(n)
    for i in range(n):
        for k in range(i, n):
            out[i] += inertia[k] + m[k] * (d[k] ** 2 + np.sum(length[i:k] ** 2))
    return out


def linear_model(params: ArmParams | DriveParams, *, m_bar: Any = None) -> JointSpaceLinearModel:
    """The decentralized motor-side model of ``params``.

    Args:
        params: the arm (K_r, F_v, J_m and, unless ``m_bar`` is given, the links), or only its
            drives (:class:`DriveParams`), in which case ``m_bar`` is required.
        m_bar: the constant diagonal of the link inertia [kg·m²], shape (n,); defaults to
            :func:`mean_link_inertia_diagonal`. Give it for arms whose M̄ is known otherwise
            (e.g. M(q) at a nominal pose, minus armature).
    """
    checks.instance("params", params, (ArmParams, DriveParams), "an ArmParams or DriveParams")
    n = params.n
    if m_bar is None:
        if not isinstance(params, ArmParams):
            raise ConfigError("m_bar: required when only the drives are given")
        m_bar = mean_link_inertia_diagonal(params)
    else:
        m_bar = checks.array("m_bar", m_bar, shape=(n,), finite=False, what=f"{n} link inertias [kg·m²]",
                             shape_note=", one inertia per joint")
        for i, value in enumerate(m_bar):
            checks.number(f"m_bar[{i}]", value, ge=0, expected="a finite inertia >= 0 kg·m²")
    kr = np.asarray(params.gear_ratios)
    m_m = np.asarray(params.rotor_inertias) + m_bar / kr**2
    bad = np.flatnonzero(m_m <= 0)
    if bad.size:
        raise ConfigError(
            f"m_bar[{bad[0]}]: motor-side inertia J_m + M̄/K_r² is {m_m[bad[0]]!r}; expected > 0 kg·m²"
        )
    f_m = np.asarray(params.viscous_friction) / kr**2
    z = np.zeros((n, n))
    A = np.block([[z, np.eye(n)], [z, -np.diag(f_m / m_m)]])
    B = np.vstack([z, np.diag(1.0 / m_m)])
    return JointSpaceLinearModel(A=A, B=B, M_m=np.diag(m_m), F_m=np.diag(f_m), gear_ratios=kr)


# ---------------------------------------------------------------------------------------------
# Design records
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class PlaceDesign:
    """A pole-placement gain, u = −K x (+ K_ref r, see :func:`reference_gain`).

    Attributes:
        K: (n, 2n) gain [N·m/rad, N·m·s/rad] (motor side).
        poles: achieved closed-loop eigenvalues, eig(A − BK) [1/s] or, discrete, eig(A_d − B_d K).
        requested_poles: the s-plane poles asked for [1/s] (discrete: mapped to z = exp(s·dt)).
        discrete: whether K was designed on the ZOH-discretized model.
        dt: sample period [s]: the discretization step (discrete) or the control period the
            continuous design was checked against (see :class:`SamplingWarning`).
    """

    K: np.ndarray
    poles: np.ndarray
    requested_poles: np.ndarray
    discrete: bool
    dt: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "K", _frozen(self.K))
        object.__setattr__(self, "poles", _frozen(self.poles, complex))
        object.__setattr__(self, "requested_poles", _frozen(self.requested_poles, complex))


@dataclass(frozen=True, eq=False)
class LqrDesign:
    """An LQR gain, u = −K x, minimizing ∫ xᵀQx + uᵀRu dt (discrete: Σ over samples).

    Attributes:
        K: (n, 2n) gain (motor side).
        S: (2n, 2n) solution of the (continuous or discrete) algebraic Riccati equation.
        poles: closed-loop eigenvalues, eig(A − BK) [1/s] or, discrete, eig(A_d − B_d K).
        Q: (2n, 2n) state weight as used. R: (n, n) input weight as used.
        discrete: whether K was designed by ``dlqr`` on the ZOH-discretized model.
        dt: sample period [s] (as in :class:`PlaceDesign`).
    """

    K: np.ndarray
    S: np.ndarray
    poles: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    discrete: bool
    dt: float

    def __post_init__(self) -> None:
        for name in ("K", "S", "Q", "R"):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(self, "poles", _frozen(self.poles, complex))


# ---------------------------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------------------------
def _check_dt(dt: Any) -> float:
    return checks.number("dt", dt, gt=0, expected="a finite sample period > 0 s")


def _check_lin(lin: Any) -> JointSpaceLinearModel:
    return checks.instance("lin", lin, JointSpaceLinearModel)


def _check_poles(lin: JointSpaceLinearModel, poles: Any) -> np.ndarray:
    n2 = 2 * lin.n
    p = checks.array("poles", poles, dtype=complex, finite=False, what=f"{n2} numbers [1/s]").ravel()
    if p.size != n2:
        checks.refuse("poles", f"2n = {n2} poles for n = {lin.n} joints", f"{p.size}: {p.tolist()}", show=False)
    for s in map(complex, p):
        if not np.isfinite(s):
            checks.refuse("poles", "finite values", s)
    for s in map(complex, p):
        if s.real >= 0:
            raise ConfigError(f"poles: pole {s!r} has real part >= 0; expected every pole in the open left half-plane")
    scale = max(1.0, float(np.max(np.abs(p))))
    for s in map(complex, p):
        if s.imag != 0:
            same = np.sum(np.abs(p - s) <= 1e-12 * scale)
            conj = np.sum(np.abs(p - np.conj(s)) <= 1e-12 * scale)
            if same != conj:
                raise ConfigError(f"poles: complex pole {s!r} has no matching conjugate {np.conj(s)!r}")
    return p


def _controllable(a: np.ndarray, b: np.ndarray) -> bool:
    import control

    return np.linalg.matrix_rank(control.ctrb(a, b)) == a.shape[0]


def _place(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``control.place`` (through the design cache)."""
    return cached("place", {"A": a, "B": b, "poles": p}, lambda: {"K": _place_now(a, b, p)}, outputs=("K",))["K"]


def _place_now(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    import control

    if not _controllable(a, b):
        raise ConfigError("lin: the pair (A, B) is not controllable; expected rank ctrb(A, B) = 2n")
    try:
        with warnings.catch_warnings():
            # scipy's YT method warns when its *robustness* iteration stops early; the poles are
            # placed regardless, and place_poles compares eig(A − BK) with the request.
            warnings.filterwarnings("ignore", message="Convergence was not reached", category=UserWarning)
            return np.asarray(control.place(a, b, p), dtype=float)
    except ValueError as exc:
        raise ConfigError(f"poles: {exc} (rank(B) = {np.linalg.matrix_rank(b)})") from None


def _per_joint(a: np.ndarray, b: np.ndarray, p: np.ndarray, n: int) -> np.ndarray:
    """Block-decentralized K: joint i's (q_m,i, q̇_m,i) loop gets poles (p[2i], p[2i+1]) (``control.acker``
    on each joint's subsystem, through the design cache)."""
    return cached("acker_per_joint", {"A": a, "B": b, "poles": p}, lambda: {"K": _per_joint_now(a, b, p, n)},
                  outputs=("K",))["K"]


def _per_joint_now(a: np.ndarray, b: np.ndarray, p: np.ndarray, n: int) -> np.ndarray:
    import control

    K = np.zeros((n, 2 * n))
    for i in range(n):
        pair = p[2 * i : 2 * i + 2]
        if pair[0].imag != 0 and not np.isclose(pair[1], np.conj(pair[0]), rtol=1e-12, atol=0):
            raise ConfigError(
                f"poles: with per_joint=True, poles {2 * i} and {2 * i + 1} ({complex(pair[0])!r}, "
                f"{complex(pair[1])!r}) belong "
                f"to joint {i}; expected both real or a conjugate pair"
            )
        if pair[0].imag == 0 and pair[1].imag != 0:
            raise ConfigError(
                f"poles: with per_joint=True, pole {2 * i + 1} ({complex(pair[1])!r}) of joint {i} is complex "
                f"but its partner {complex(pair[0])!r} is real; expected both real or a conjugate pair"
            )
        idx = [i, n + i]
        a_i, b_i = a[np.ix_(idx, idx)], b[np.ix_(idx, [i])]
        if not _controllable(a_i, b_i):
            raise ConfigError(f"lin: joint {i}'s subsystem is not controllable; expected rank 2")
        if np.any(np.abs(a[np.ix_(idx, [j for j in range(2 * n) if j not in idx])]) > 0) or np.count_nonzero(
            np.delete(b[idx], i, axis=1)
        ):
            raise ConfigError("lin: per_joint=True needs a model whose joints are decoupled in A and B")
        K[i, idx] = np.real(np.asarray(control.acker(a_i, b_i, pair), dtype=complex)).ravel()
    return K


def _check_placement(requested: np.ndarray, achieved: np.ndarray) -> None:
    """Warn (RuntimeWarning) if some achieved pole is not where it was asked to be.

    The tolerance, 1e-6 relative, allows the √eps spread a repeated eigenvalue shows under
    rounding (a double pole at −10 comes back as −10 ± 1.5e-7j) and flags ill-conditioned
    placements whose gains would not do what was asked.
    """
    scale = max(1.0, float(np.max(np.abs(requested))))
    for z in requested:
        miss = float(np.min(np.abs(achieved - z)))
        if miss > 1e-6 * scale:
            warnings.warn(
                f"pole placement is inaccurate: requested {complex(z):.6g}, nearest achieved pole is "
                f"{miss:.3g} away; the problem is ill-conditioned",
                RuntimeWarning,
                stacklevel=3,
            )
            return


def sampling_warnings(poles: Any, dt: float) -> list[str]:
    """Messages for each continuous pole s [1/s] with |s|·dt > :data:`SAMPLING_LIMIT` (empty if none)."""
    dt = _check_dt(dt)
    out = []
    for s in np.atleast_1d(np.asarray(poles, dtype=complex)):
        if abs(s) * dt > SAMPLING_LIMIT:
            out.append(
                f"closed-loop pole {complex(s):.6g} 1/s has |s|·dt = {abs(s) * dt:.3g} at dt = {dt:g} s "
                f"(> {SAMPLING_LIMIT}); sampled with a zero-order hold it loses much of its margin "
                "and may be unstable: check sampled_closed_loop_poles or design with discrete=True"
            )
    return out


def _warn_sampling(poles: np.ndarray, dt: float) -> None:
    messages = sampling_warnings(poles, dt)
    if messages:  # one warning per design, naming every fast pole
        warnings.warn("; ".join(messages), SamplingWarning, stacklevel=3)


def sampled_closed_loop_poles(lin: JointSpaceLinearModel, K: Any, dt: float = DEFAULT_DT) -> np.ndarray:
    """eig(A_d − B_d K) for gain ``K`` (n, 2n) run at period ``dt`` [s] through a ZOH.

    The sampled loop is stable when every returned |z| < 1.
    """
    lin = _check_lin(lin)
    K = _check_gain(lin, K)
    ad, bd = lin.discretize(dt)
    return np.linalg.eigvals(ad - bd @ K)


def _check_gain(lin: JointSpaceLinearModel, K: Any) -> np.ndarray:
    return checks.array("K", K, shape=(lin.n, 2 * lin.n), what=f"a real ({lin.n}, {2 * lin.n}) gain")


# ---------------------------------------------------------------------------------------------
# Pole placement
# ---------------------------------------------------------------------------------------------
def place_poles(
    lin: JointSpaceLinearModel,
    poles: Any,
    *,
    discrete: bool = False,
    dt: float = DEFAULT_DT,
    per_joint: bool = False,
) -> PlaceDesign:
    """State feedback K placing the closed-loop poles (``control.place``, scipy's YT method).

    Args:
        lin: the linear model.
        poles: 2n continuous-time (s-plane) poles [1/s], each with Re < 0; complex ones in
            conjugate pairs; each value at most n = rank(B) times.
        discrete: design on the ZOH discretization at ``dt`` instead. The requested s-plane poles
            are then mapped to z = exp(s·dt), the poles a sampled system with those continuous
            dynamics has, so one pole list means the same closed-loop speed in both designs.
            Their imaginary parts must satisfy |Im s|·dt < π (no aliasing).
        dt: sample period [s]. Continuous designs are checked against it: a pole with
            |s|·dt > :data:`SAMPLING_LIMIT` emits a :class:`SamplingWarning`.
        per_joint: place poles (p[2i], p[2i+1]) on joint i's own second-order loop (Ackermann on
            each 2-state subsystem), so K couples no joints: a truly decentralized gain. By default
            (as the report's MATLAB ``place``) the 2n poles go to the MIMO system and the YT
            method is free to choose eigenvectors that couple the joints.

    Raises:
        ConfigError: bad pole list (count, finite, half-plane, conjugates, multiplicity), or an
            uncontrollable (A, B).
    """
    lin = _check_lin(lin)
    dt = _check_dt(dt)
    p = _check_poles(lin, poles)
    if discrete:
        for s in map(complex, p):
            if abs(s.imag) * dt >= math.pi:
                raise ConfigError(
                    f"poles: pole {s!r} has |Im s|·dt = {abs(s.imag) * dt:.3g} >= π at dt = {dt:g} s; "
                    "expected poles below the Nyquist frequency for a discrete design"
                )
        ad, bd = lin.discretize(dt)
        K = _per_joint(ad, bd, np.exp(p * dt), lin.n) if per_joint else _place(ad, bd, np.exp(p * dt))
        achieved = np.linalg.eigvals(ad - bd @ K)
    else:
        K = _per_joint(lin.A, lin.B, p, lin.n) if per_joint else _place(lin.A, lin.B, p)
        achieved = np.linalg.eigvals(lin.A - lin.B @ K)
        _warn_sampling(achieved, dt)
    _check_placement(np.exp(p * dt) if discrete else p, achieved)
    return PlaceDesign(K=K, poles=achieved, requested_poles=p, discrete=bool(discrete), dt=dt)


# ---------------------------------------------------------------------------------------------
# LQR
# ---------------------------------------------------------------------------------------------
def _weight(name: str, value: Any, size: int, *, definite: bool) -> np.ndarray:
    what = "positive definite" if definite else "positive semidefinite"
    if isinstance(value, bool):
        checks.refuse(name, f"a number, ({size},) diagonal or ({size}, {size}) {what} matrix", value)
    w = checks.array(name, value, finite=False, what=f"a number, ({size},) diagonal or ({size}, {size}) {what} matrix")
    if not np.all(np.isfinite(w)):
        checks.refuse(name, "finite weights", w.tolist())
    if w.ndim == 0:
        w = float(w) * np.eye(size)
    elif w.shape == (size,):
        w = np.diag(w)
    elif w.shape != (size, size):
        checks.refuse(name, f"a number, shape ({size},) or ({size}, {size})", f"shape {w.shape}", show=False)
    scale = max(1.0, float(np.max(np.abs(w))))
    asym = float(np.max(np.abs(w - w.T)))
    if asym > 1e-12 * scale:
        raise ConfigError(f"{name}: expected a symmetric matrix, got max |{name} − {name}ᵀ| = {asym:.3g}")
    w = 0.5 * (w + w.T)
    lam = float(np.min(np.linalg.eigvalsh(w)))
    if definite and lam <= 0:
        raise ConfigError(f"{name}: expected {what} (every eigenvalue > 0), got smallest eigenvalue {lam:.6g}")
    if not definite and lam < -1e-12 * scale:
        raise ConfigError(f"{name}: expected {what} (every eigenvalue >= 0), got smallest eigenvalue {lam:.6g}")
    return w


def lqr_gains(
    lin: JointSpaceLinearModel, Q: Any, R: Any, *, discrete: bool = False, dt: float = DEFAULT_DT
) -> LqrDesign:
    """LQR state feedback (``control.lqr``; ``discrete=True``: ZOH ``c2d`` then ``control.dlqr``).

    Args:
        lin: the linear model.
        Q: state weight: a number (× I), a (2n,) diagonal or a (2n, 2n) symmetric PSD matrix, on
            x = (q_m, q̇_m) [1/rad², s²/rad²] up to a common cost unit.
        R: input weight: a number, (n,) diagonal or (n, n) symmetric positive-definite matrix
            [1/(N·m)²].
        discrete: design by ``dlqr`` on the sampled model. Its cost is Σ_k x_kᵀQx_k + u_kᵀRu_k
            per sample, not the continuous integral: the same Q, R do not give the same gains.
        dt: sample period [s]; continuous designs with a closed-loop pole beyond
            |s|·dt > :data:`SAMPLING_LIMIT` emit a :class:`SamplingWarning`.

    Raises:
        ConfigError: Q or R malformed (shape, symmetry, definiteness, finiteness), or the Riccati
            equation has no stabilizing solution (e.g. Q puts no weight on the integrating q_m).
    """
    lin = _check_lin(lin)
    dt = _check_dt(dt)
    n = lin.n
    Qm = _weight("Q", Q, 2 * n, definite=False)
    Rm = _weight("R", R, n, definite=True)
    a, b = lin.discretize(dt) if discrete else (lin.A, lin.B)

    def riccati() -> dict[str, np.ndarray]:
        import control  # on a cache miss only

        K, S, _ = (control.dlqr if discrete else control.lqr)(a, b, Qm, Rm)
        return {"K": np.asarray(K, dtype=float), "S": np.asarray(S, dtype=float)}

    try:
        out = cached("dlqr" if discrete else "lqr", {"A": a, "B": b, "Q": Qm, "R": Rm}, riccati, outputs=("K", "S"))
        K, S = out["K"], out["S"]
        poles = np.linalg.eigvals(a - b @ K)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ConfigError(
            f"Q: the Riccati equation has no stabilizing solution for these weights ({exc}); "
            "expected Q to weight every joint position q_m (the integrators must be detectable)"
        ) from None
    stable = np.all(np.abs(poles) < 1) if discrete else np.all(poles.real < 0)
    if not stable:
        worst = poles[np.argmax(np.abs(poles))] if discrete else poles[np.argmax(poles.real)]
        raise ConfigError(
            f"Q: the LQR loop is not asymptotically stable (closed-loop pole {complex(worst):.6g}); "
            "expected Q to weight every joint position q_m (the integrators must be detectable)"
        )
    if not discrete:
        _warn_sampling(poles, dt)
    return LqrDesign(K=K, S=np.asarray(S, dtype=float), poles=poles, Q=Qm, R=Rm, discrete=bool(discrete), dt=dt)


# ---------------------------------------------------------------------------------------------
# Reference gain
# ---------------------------------------------------------------------------------------------
def reference_gain(lin: JointSpaceLinearModel, K: Any) -> np.ndarray:
    """K_ref (n, n) of the report's Fig. 3: u = K_ref r − K x has unit DC gain from r to q_m.

    r is the motor-side position reference q_m,d = K_r q_d [rad]. K_ref = −(C_p (A − BK)⁻¹ B)⁻¹
    with C_p = [I 0]. For this plant (pure integrators in q_m) it equals the position block of K,
    which is the report's u = K(x_d − x) with x_d = (q_m,d, 0). It holds for discrete gains too:
    a ZOH-sampled loop at rest sits at an equilibrium of the continuous one.
    """
    lin = _check_lin(lin)
    K = _check_gain(lin, K)
    n = lin.n
    acl = lin.A - lin.B @ K
    cp = np.hstack([np.eye(n), np.zeros((n, n))])
    try:
        dc = cp @ np.linalg.solve(acl, lin.B)
        return -np.linalg.inv(dc)
    except np.linalg.LinAlgError:
        raise ConfigError("K: A − BK is singular; expected a gain with an invertible position block") from None

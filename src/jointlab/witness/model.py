"""The authors' 2R model, in their units: a port of ``lib_2r/`` of RickyMexx/ttc-decentralized.

Units are the authors' own, not SI: time in milliseconds, lengths in metres, masses in kilograms,
so q [rad], q̇ [rad/ms], q̈ [rad/ms²] and torques in kg·m²/ms² (= 1e6 N·m). Their gravity
``g0 = 0.00981`` [m/ms²] is 9810 m/s², a thousand times Earth's; :attr:`Corrections.si_gravity`
replaces it with 9.81e-6 m/ms² (9.81 m/s²). Their friction ``D = diag(1, 1)`` [kg·m²/ms] is
1000 N·m·s/rad; :attr:`Corrections.si_friction` makes it the report's F_v = 1 N·m·s/rad read in
SI (1e-3 in these units).

The coefficients are their ``eval_2r_params.m``, errors included (a4 = g(m1 l1 + m2 d1), a5 =
g m2 l2; :attr:`Corrections.corrected_gravity` uses g(m1 d1 + m2 l1) and g m2 d2, as
:mod:`jointlab.arm.analytic`). The step is ``step_2r_model.m``: semi-implicit Euler at dt with
the clamps q̈ ±5, q̇ ±5.01, q ±2π applied in that order (:attr:`Corrections.no_clamps` drops
them). ``M \\ b`` is solved by Cholesky, as MATLAB's ``mldivide`` does for a symmetric matrix
with a positive diagonal: the replays of the authors' logs depend on it at the last bits.

This is a reference model beside the analytic 2R, not a plant: nothing in jointlab's loop runs it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.linalg.lapack

from jointlab.errors import ConfigError

__all__ = [
    "G0_AUTHORS",
    "G0_SI",
    "DT_MS",
    "Corrections",
    "AuthorsArm",
    "coefficients",
    "mass_matrix",
    "coriolis_matrix",
    "gravity",
    "step",
]

#: The authors' gravity constant [m/ms²] (exp_main.m line 37): 9810 m/s².
G0_AUTHORS = 0.00981
#: Earth's gravity in the same units [m/ms²]: 9.81 m/s².
G0_SI = 9.81e-6
#: The authors' step [ms] (exp_main.m line 18).
DT_MS = 1.0
#: Clamps of exp_main.m lines 42–59: q̈ [rad/ms²], q̇ [rad/ms], q [rad], u [kg·m²/ms²].
DDQ_LIMIT = 5.0
DQ_LIMIT = 5.01
Q_LIMIT = float(np.deg2rad(360.0))
U_LIMIT = 5.0
#: Reading the authors' numbers in SI: one of their time units is this many seconds, one of their
#: torque units (kg·m²/ms²) this many N·m.
SECOND_PER_MS = 1e-3
NM_PER_UNIT = 1e6


@dataclass(frozen=True)
class Corrections:
    """The authors' map changed one step at a time toward correct physics; all off is their loop.

    Attributes:
        si_gravity: g0 = 9.81e-6 m/ms² (9.81 m/s²) instead of their 0.00981.
        si_friction: F_v = 1 N·m·s/rad (1e-3 kg·m²/ms), the report's Table 1 read in SI, instead of
            their D = diag(1, 1) in ms units (1000 N·m·s/rad); the mismatch's ±n_r/5 scales with it.
        corrected_gravity: a4 = g(m1 d1 + m2 l1), a5 = g m2 d2 instead of g(m1 l1 + m2 d1), g m2 l2.
        no_clamps: no clamp on q̈, q̇, q (the model) nor on u (the loop).
        kr_consistent_pp: the pole-placement family (pp, pp_er, pp_sm, lqr) feeds the motor-side
            state x = K_r (q − q_d) it was designed for, instead of their K_r⁻¹ (q − q_d).
        full_coupling: pp_er's disturbance d uses q̇_m = K_r q̇ and q̈_m = K_r q̈ (eq. 12), instead
            of their q̇, q̈, which compensates the coupling terms by 1/K_r (¼ here).
    """

    si_gravity: bool = False
    si_friction: bool = False
    corrected_gravity: bool = False
    no_clamps: bool = False
    kr_consistent_pp: bool = False
    full_coupling: bool = False

    def __post_init__(self):
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):
                raise ConfigError(f"Corrections.{name}: expected true or false, got {value!r}")

    @property
    def any(self) -> bool:
        """True when any correction is on (the loop is no longer the authors')."""
        return any(getattr(self, name) for name in self.__dataclass_fields__)


def _pair(name: str, value) -> tuple[float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigError(f"AuthorsArm.{name}: expected two positive finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]))


@dataclass(frozen=True)
class AuthorsArm:
    """The arm of exp_main.m lines 34–40, in the authors' units.

    Attributes:
        m: link masses [kg].
        l: link lengths [m].
        d: COM offsets along each link [m].
        N: reduction ratios K_r (the diagonal of their ``N``) [-].
        D: viscous friction (the diagonal of their ``D``) [kg·m²/ms per rad].
    """

    m: tuple[float, float] = (10.0, 10.0)
    l: tuple[float, float] = (1.0, 1.0)
    d: tuple[float, float] = (0.5, 0.5)
    N: tuple[float, float] = (4.0, 4.0)
    D: tuple[float, float] = field(default=(1.0, 1.0))

    def __post_init__(self):
        for name in ("m", "l", "d", "N", "D"):
            object.__setattr__(self, name, _pair(name, getattr(self, name)))


def coefficients(arm: AuthorsArm, g0: float = G0_AUTHORS, *, corrected_gravity: bool = False) -> np.ndarray:
    """a = (a1..a5) of eval_2r_params.m: a1..a3 [kg·m²], a4, a5 [kg·m²/ms²] for g0 [m/ms²].

    With ``corrected_gravity`` a4 = g(m1 d1 + m2 l1), a5 = g m2 d2; otherwise the authors' (and
    the report's printed) g(m1 l1 + m2 d1), g m2 l2. I_zz = m l²/12 (their code; the report
    prints (l/12) m l²)."""
    m, l, d = arm.m, arm.l, arm.d
    i1 = (1 / 12) * m[0] * l[0] ** 2
    i2 = (1 / 12) * m[1] * l[1] ** 2
    a = np.zeros(5)
    a[0] = i1 + i2 + m[0] * d[0] ** 2 + m[1] * d[1] ** 2 + m[1] * l[0] ** 2
    a[1] = m[1] * l[0] * d[1]
    a[2] = i2 + m[1] * d[1] ** 2
    if corrected_gravity:
        a[3] = g0 * (m[0] * d[0] + m[1] * l[0])
        a[4] = g0 * m[1] * d[1]
    else:
        a[3] = g0 * (m[0] * l[0] + m[1] * d[0])
        a[4] = g0 * m[1] * l[1]
    return a


def mass_matrix(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """M(q) of eval_2r_M.m [kg·m²] (no rotor inertia: the authors have none)."""
    c2 = np.cos(q[1])
    return np.array([[a[0] + 2 * a[1] * c2, a[2] + a[1] * c2], [a[2] + a[1] * c2, a[2]]])


def mass_matrix_bar(a: np.ndarray) -> np.ndarray:
    """M̄ = diag(a1, a3) of eval_2r_M_decomp.m [kg·m²]."""
    return np.diag([a[0], a[2]])


def delta_mass_matrix(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """ΔM(q) = M(q) − M̄ of eval_2r_M_decomp.m [kg·m²]."""
    c2 = np.cos(q[1])
    return np.array([[2 * a[1] * c2, a[2] + a[1] * c2], [a[2] + a[1] * c2, 0.0]])


def coriolis_matrix(a: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """C(q, q̇) of eval_2r_C.m [kg·m²/ms]; C q̇ is the Coriolis and centrifugal torque."""
    s2 = np.sin(q[1])
    return np.array([[-a[1] * s2 * dq[1], -a[1] * s2 * (dq[0] + dq[1])], [a[1] * s2 * dq[0], 0.0]])


def gravity(a: np.ndarray, q: np.ndarray) -> np.ndarray:
    """g(q) of eval_2r_G.m [kg·m²/ms²]."""
    g1 = a[3] * np.cos(q[0])
    g2 = a[4] * np.cos(q[0] + q[1])
    return np.array([g1 + g2, g2])


def solve_spd(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``M \\ b`` as MATLAB computes it for a symmetric M with a positive diagonal (Cholesky).

    LAPACK's potrf and potrs, the routines of SciPy's ``cho_factor``/``cho_solve``, called directly
    (the wrappers' checks cost more than the 2×2 solve): the same bits. A non-finite M or b is a
    ValueError and a matrix that is not positive definite a LinAlgError, as through the wrappers."""
    if not (np.isfinite(M).all() and np.isfinite(b).all()):
        raise ValueError("array must not contain infs or NaNs")
    c, info = _POTRF(M, lower=0, clean=0)
    if info != 0:
        raise np.linalg.LinAlgError(f"{info}-th leading minor not positive definite")
    x, info = _POTRS(c, b, lower=0)
    if info != 0:
        raise ValueError(f"illegal value in {-info}-th argument of internal potrs")
    return x


_POTRF, _POTRS = scipy.linalg.lapack.get_lapack_funcs(("potrf", "potrs"), (np.zeros((2, 2)),))


def step(q: np.ndarray, dq: np.ndarray, u: np.ndarray, a: np.ndarray, D: np.ndarray, *,
         dt: float = DT_MS, clamps: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of step_2r_model.m: q̈ = M⁻¹(u − (C + D) q̇ − g), then q̇ += q̈ dt, q += q̇ dt
    (semi-implicit Euler), each clamped in turn when ``clamps``. Returns the new (q, q̇, q̈).

    q [rad], dq [rad/ms], u [kg·m²/ms²], D (2, 2) [kg·m²/ms], dt [ms]."""
    M = mass_matrix(a, q)
    C = coriolis_matrix(a, q, dq)
    ddq = solve_spd(M, u - (C + D) @ dq - gravity(a, q))
    if clamps:
        ddq = np.minimum(np.maximum(ddq, -DDQ_LIMIT), DDQ_LIMIT)
    dq = dq + ddq * dt
    if clamps:
        dq = np.minimum(np.maximum(dq, -DQ_LIMIT), DQ_LIMIT)
    q = q + dq * dt
    if clamps:
        q = np.minimum(np.maximum(q, -Q_LIMIT), Q_LIMIT)
    return q, dq, ddq

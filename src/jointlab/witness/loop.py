"""The authors' discrete loop: a port of ``script_exp/exp_main.m`` and ``lib_ctrl/``.

One iteration i = 1..T of exp_main.m (dt = 1 ms): log the row (q, q̇, q̈, q_d, e, u), advance q_d
(tracking), e = q_d − q, the law, clamp u to ±5, step the model (:func:`jointlab.witness.model.step`),
e_prev = e. So row k (k = 0..T−1) holds the state at t = k ms and the torque u that moved the arm
from row k−1 to row k (u = 0 at row 0); e at row k is the error the law saw at iteration k.

The laws, as lib_ctrl/ writes them (a_c: the coefficients the controller sees, the mismatched a_r
when ``mismatch``; D its friction; N = K_r):

- ``free``: u = 0.
- ``pd``: u = K_p e + K_d (e − e_prev) (their derivative is the backward difference per step).
- ``fbl``: u = M(q) y + C q̇ + D q̇ + g(q) with y = K_p e + K_d (e − e_prev).
- ``pp``, ``lqr``: u = N (−K x), x = (N⁻¹(q − q_d), N⁻¹(q̇ − q̇_d)), K = place or lqr on
  A = [0 I; 0 −M_m⁻¹F_m], B = [0; M_m⁻¹], M_m = N⁻¹M̄N⁻¹, F_m = N⁻¹DN⁻¹.
- ``pp_er``: u = N (−K x + d), d = N⁻¹ΔM N⁻¹ q̈ + N⁻¹C N⁻¹ q̇ + N⁻¹g with the last step's q̈.
- ``pp_sm``: u = N (−K x + K_s sat(S, φ)), S = γ e + (e − e_prev); designed on the nominal
  coefficients even in the mismatch runs (exp_main.m line 135 passes ``a``, not ``ar``).

Mismatch (exp_main.m lines 61–68): the plant keeps the nominal a and friction
D_r = D − diag(n_r/5, −n_r/5), n_r = 0.5; the controllers get a_r, from MATLAB's ``rng(42)`` and
``normrnd``. MATLAB's normal generator (a Ziggurat on its Mersenne twister) has no Python twin, so
a_r is identified from the authors' own fbl mismatch logs (:func:`jointlab.witness.logs.mismatch_coefficients`),
linear least squares on their rows: fbl's torque is linear in a.

MATLAB's ``place`` returns, for this block-diagonal pair (A, B), a decoupled gain that python-control's
``place`` and SciPy's ``place_poles`` do not (theirs couple the joints, with the same spectrum): the
port places each joint's 2×2 block, joint 2 from the first two requested poles and joint 1 from the
last two, the assignment MATLAB made in all three pole sets of the logs (tests/test_witness.py
identifies K from the logs and checks it).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from jointlab.errors import ConfigError
from jointlab.witness import model
from jointlab.witness.model import AuthorsArm, Corrections

__all__ = [
    "UndeterminedByLogs",
    "CONTROLLERS",
    "EXPERIMENTS",
    "AuthorsGains",
    "AuthorsTable",
    "WitnessRun",
    "Rung",
    "LADDER",
    "state_space",
    "place_authors",
    "simulate",
    "run",
    "ladder",
    "controller_torque",
    "loop_poles",
]

#: Every law of lib_ctrl/ that the authors' logs cover (``gravity``: controller_gravity.m, the
#: compensation u = n(q, q̇) of the report's Fig. 1, run by exp_gravity_nom_real.m).
CONTROLLERS = ("free", "pd", "fbl", "pp", "pp_er", "pp_sm", "lqr", "gravity")
#: The experiments: exp_main.m's regulation to q_d = (π/2, −π/2) and its tracking reference, and
#: exp_gravity_nom_real.m's hold at q_d = (0, 0) from rest there.
EXPERIMENTS = ("regulation", "tracking", "hold")
#: The pole-placement family: the laws that feed x = N⁻¹(q − q_d).
PP_FAMILY = ("pp", "pp_er", "pp_sm", "lqr")
#: A logged magnitude above this [their units] counts as diverged (the run stops there).
DIVERGED = 1e12
#: The laws that see the mismatched coefficients a_r (pd and free use none; pp_sm is designed on a).
USES_A_REAL = ("fbl", "pp", "pp_er", "lqr", "gravity")
#: The mismatch factor n_r of exp_main.m line 64.
N_R = 0.5
Q_START = (0.0, 0.0)
Q_GOAL = (np.pi / 2, -np.pi / 2)
Q_HOLD = (0.0, 0.0)


class UndeterminedByLogs(ConfigError):
    """A run needs a quantity the authors' logs do not determine (their perturbed m, l, d)."""


def _floats(owner: str, name: str, value, size: int) -> tuple[float, ...]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        arr = np.array([np.nan])
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{owner}.{name}: expected {size} finite numbers, got {value!r}")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class AuthorsGains:
    """The gains of exp_main.m (lines 70–88), in the authors' ms units, as they were when their logs
    were written (commit 717d776, the exp_main.m of the logs' commit 6d8059f). Their later exp_main.m
    (HEAD) has γ = (1, 1.1), φ = (0.6, 0.5), Q = diag(1.2, 1.2, 1.5, 1.5), R = I: the gains of
    exp_track_real_pp_sm.csv and exp_reg_nom_lqr_2.csv.

    Attributes:
        kp_fbl, kd_fbl: FBL's K_p [1/ms²], K_d [1/ms per step] (exp_main.m lines 71–72).
        kp_pd, kd_pd: PD's K_p, K_d [kg·m²/ms² per rad] (lines 74–75). The report's Table 2 prints
            these two pairs swapped: (1, 3) for FBL, (0.05, 1) for PD.
        poles_pp, poles_pp_er, poles_sm: requested poles [1/ms] of pp, pp_er, pp_sm.
        gamma_sm, phi_sm, ks_sm: pp_sm's γ [1/ms], boundary layer φ [rad/ms], K_s [kg·m²/ms²].
        q_lqr, r_lqr: diagonals of LQR's Q (on x) and R (on u_m).
    """

    kp_fbl: float = 0.05
    kd_fbl: float = 1.0
    kp_pd: float = 1.0
    kd_pd: float = 3.0
    poles_pp: tuple[float, ...] = (-1.3, -1.5, -1.1, -1.8)
    poles_pp_er: tuple[float, ...] = (-0.5, -0.4, -0.2, -0.6)
    poles_sm: tuple[float, ...] = (-0.6, -0.3, -0.5, -0.4)
    gamma_sm: tuple[float, float] = (1.0, 1.0)
    phi_sm: tuple[float, float] = (1.0, 1.0)
    ks_sm: tuple[float, float] = (0.8, 0.3)
    q_lqr: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    r_lqr: tuple[float, float] = (2.0, 2.0)

    def __post_init__(self):
        for name in ("kp_fbl", "kd_fbl", "kp_pd", "kd_pd"):
            value = getattr(self, name)
            object.__setattr__(self, name, _floats("AuthorsGains", name, [value], 1)[0])
        for name, size in (("poles_pp", 4), ("poles_pp_er", 4), ("poles_sm", 4), ("gamma_sm", 2),
                           ("phi_sm", 2), ("ks_sm", 2), ("q_lqr", 4), ("r_lqr", 2)):
            object.__setattr__(self, name, _floats("AuthorsGains", name, getattr(self, name), size))
        if min(self.phi_sm) <= 0:
            raise ConfigError(f"AuthorsGains.phi_sm: expected positive boundary layers, got {self.phi_sm}")
        if min(self.r_lqr) <= 0 or min(self.q_lqr) < 0:
            raise ConfigError(f"AuthorsGains.q_lqr/r_lqr: expected Q ≥ 0 and R > 0, got {self.q_lqr}, {self.r_lqr}")


@dataclass(frozen=True)
class AuthorsTable:
    """A run in the authors' CSV layout and units: one row per ms, each field (T, 2).

    q [rad], dq [rad/ms], ddq [rad/ms²], qd [rad], err [rad], u [kg·m²/ms²] (their "Nm")."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    qd: np.ndarray
    err: np.ndarray
    u: np.ndarray

    COLUMNS = ("q1", "q2", "dq1", "dq2", "ddq1", "ddq2", "qd1", "qd2", "e1", "e2", "u1", "u2")

    @classmethod
    def from_matrix(cls, X: np.ndarray) -> "AuthorsTable":
        """From a (T, 12) matrix in the CSV's column order (:attr:`COLUMNS`)."""
        parts = [np.array(X[:, 2 * k: 2 * k + 2], dtype=float) for k in range(6)]
        for p in parts:
            p.setflags(write=False)
        return cls(*parts)

    def matrix(self) -> np.ndarray:
        """The (T, 12) matrix in the CSV's column order."""
        return np.hstack([self.q, self.dq, self.ddq, self.qd, self.err, self.u])

    def __len__(self) -> int:
        return len(self.q)


@dataclass(frozen=True)
class WitnessRun:
    """One run of the authors' loop, in SI and in their units (``raw``).

    Attributes:
        controller, experiment, mismatch, corrections, gains: what ran.
        raw: the rows in the authors' units and layout (:class:`AuthorsTable`).
        clamped: (T, 2) bool, True where the logged u of that row was cut by the ±5 clamp.
        diverged_row: the first row the run could not compute (its state left the finite
            numbers or exceeded 1e12; rows from there on are NaN), or None for a complete run.
    """

    controller: str
    experiment: str
    mismatch: bool
    corrections: Corrections
    gains: AuthorsGains
    raw: AuthorsTable
    clamped: np.ndarray
    diverged_row: int | None = None

    @property
    def t(self) -> np.ndarray:
        """Time of each row [s]: row k is t = k ms."""
        return np.arange(len(self.raw)) * model.SECOND_PER_MS

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad]."""
        return self.raw.q

    @property
    def qd(self) -> np.ndarray:
        """Reference positions [rad] (q_d of the row, as logged)."""
        return self.raw.qd

    @property
    def dq(self) -> np.ndarray:
        """Joint velocities [rad/s]."""
        return self.raw.dq / model.SECOND_PER_MS

    @property
    def ddq(self) -> np.ndarray:
        """Joint accelerations [rad/s²]."""
        return self.raw.ddq / model.SECOND_PER_MS ** 2

    @property
    def u(self) -> np.ndarray:
        """Joint torques [N·m]: their kg·m²/ms² × 1e6 (mass kg, length m, time ms)."""
        return self.raw.u * model.NM_PER_UNIT

    def first_clamped_row(self) -> int | None:
        """Index of the first row whose u was clamped (row 0 is the initial state), or None."""
        rows = np.flatnonzero(self.clamped.any(axis=1))
        return int(rows[0]) if rows.size else None


def state_space(a: np.ndarray, N: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of controller_pp.m in motor-side coordinates [1/ms]: M_m = N⁻¹M̄N⁻¹, F_m = N⁻¹DN⁻¹,
    A = [0 I; 0 −M_m⁻¹F_m], B = [0; M_m⁻¹]."""
    Ni = np.linalg.inv(N)
    Mbr = np.linalg.solve(N, model.mass_matrix_bar(a)) @ Ni
    Dbr = np.linalg.solve(N, D) @ Ni
    Mi = np.linalg.inv(Mbr)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [np.zeros((2, 2)), -Mi @ Dbr]])
    B = np.vstack([np.zeros((2, 2)), Mi])
    return A, B


def place_authors(A: np.ndarray, B: np.ndarray, poles) -> np.ndarray:
    """K (2, 4) with eig(A − BK) = ``poles`` for the block-diagonal (A, B) of :func:`state_space`,
    as MATLAB's ``place`` returned it in the authors' runs: decoupled, joint 2 placed at
    poles[0:2] and joint 1 at poles[2:4]. Each pair must be real or complex conjugate."""
    p = np.asarray(poles, dtype=complex)
    if p.shape != (4,) or not np.all(np.isfinite(p)):
        raise ConfigError(f"poles: expected 4 finite poles, got {poles!r}")
    K = np.zeros((2, 4))
    for joint, pair in ((1, p[0:2]), (0, p[2:4])):
        total, product = pair[0] + pair[1], pair[0] * pair[1]
        if abs(total.imag) > 1e-12 * max(1.0, abs(total)) or abs(product.imag) > 1e-12 * max(1.0, abs(product)):
            raise ConfigError(f"poles: joint {joint + 1}'s pair {pair.tolist()} is neither real nor conjugate")
        b = B[2 + joint, joint]
        f = -A[2 + joint, 2 + joint]
        # s² + (f + b k_d) s + b k_p = (s − p1)(s − p2)
        K[joint, joint] = product.real / b
        K[joint, 2 + joint] = (-total.real - f) / b
    return K


def _lqr(A, B, q_diag, r_diag) -> np.ndarray:
    """The continuous LQR gain K = R⁻¹BᵀX, X the stabilizing solution of the Riccati equation: what
    python-control's ``lqr(A, B, Q, R)`` computes without slycot (its ``care``: SciPy's
    ``solve_continuous_are``, then ``np.linalg.solve(R, B.T @ X)``), the same calls without importing
    python-control (seconds on a loaded machine). tests/test_witness.py holds it to ``control.lqr``."""
    import scipy.linalg

    A, B = np.array(A, ndmin=2, dtype=float), np.array(B, ndmin=2, dtype=float)
    Q, R = np.array(np.diag(q_diag), ndmin=2, dtype=float), np.array(np.diag(r_diag), ndmin=2, dtype=float)
    X = scipy.linalg.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ X)


def _sat(s: float, phi: float) -> float:
    """eval_2r_sat.m: sign(s), or s/φ inside the layer |s| ≤ φ."""
    return s / phi if abs(s) <= phi else float(np.sign(s))


@dataclass(frozen=True)
class _Setup:
    controller: str
    tracking: bool
    gains: AuthorsGains
    corrections: Corrections
    a: np.ndarray          # plant (nominal) coefficients
    a_ctrl: np.ndarray     # what fbl, pp, pp_er, lqr see
    N: np.ndarray
    D: np.ndarray          # controller friction
    Dr: np.ndarray         # plant friction
    K: np.ndarray | None = field(default=None)
    goal: tuple[float, float] = Q_GOAL


def _setup(controller: str, experiment: str, mismatch: bool, gains: AuthorsGains, arm: AuthorsArm,
           corrections: Corrections, a_real: np.ndarray | None, n_r: float = N_R) -> _Setup:
    if controller not in CONTROLLERS:
        raise ConfigError(f"controller: expected one of {', '.join(CONTROLLERS)}, got {controller!r}")
    if experiment not in EXPERIMENTS:
        raise ConfigError(f"experiment: expected one of {', '.join(EXPERIMENTS)}, got {experiment!r}")
    g0 = model.G0_SI if corrections.si_gravity else model.G0_AUTHORS
    a = model.coefficients(arm, g0, corrected_gravity=corrections.corrected_gravity)
    scale = model.SECOND_PER_MS if corrections.si_friction else 1.0
    nr = n_r if mismatch else 0.0
    D = np.diag(arm.D) * scale
    Dr = (np.diag(arm.D) - np.diag([nr / 5, -nr / 5])) * scale
    a_ctrl = a
    if mismatch and controller in USES_A_REAL:
        if a_real is None:
            raise ConfigError("mismatch: the controller's coefficients a_r are needed (a_real)")
        a_ctrl = np.array(a_real, dtype=float)
        # what each law reads: pp and lqr's design a1..a3, gravity compensation a2, a4, a5
        needed = {"pp": a_ctrl[:3], "lqr": a_ctrl[:3], "gravity": a_ctrl[[1, 3, 4]]}.get(controller, a_ctrl)
        if a_ctrl.shape != (5,) or not np.all(np.isfinite(needed)):
            raise ConfigError(f"a_real: expected 5 finite coefficients, got {a_real!r}")
    N = np.diag(arm.N)
    K = None
    if controller in PP_FAMILY:
        design = a if controller == "pp_sm" else a_ctrl
        A, B = state_space(design, N, D)
        if controller == "lqr":
            K = _lqr(A, B, gains.q_lqr, gains.r_lqr)
        else:
            poles = {"pp": gains.poles_pp, "pp_er": gains.poles_pp_er, "pp_sm": gains.poles_sm}[controller]
            K = place_authors(A, B, poles)
    goal = Q_HOLD if experiment == "hold" else Q_GOAL
    return _Setup(controller, experiment == "tracking", gains, corrections, a, a_ctrl, N, D, Dr, K, goal)


def _law(s: _Setup, q, dq, ddq, qd, dqd, err, err_prec) -> np.ndarray:
    c, g, N = s.controller, s.gains, s.N
    if c == "free":
        return np.zeros(2)
    if c == "pd":
        return g.kp_pd * err + g.kd_pd * (err - err_prec)
    if c == "gravity":
        a = s.a_ctrl
        return model.coriolis_matrix(a, q, dq) @ dq + s.D @ dq + model.gravity(a, q)
    if c == "fbl":
        y = g.kp_fbl * err + g.kd_fbl * (err - err_prec)
        a = s.a_ctrl
        return model.mass_matrix(a, q) @ y + model.coriolis_matrix(a, q, dq) @ dq + s.D @ dq + model.gravity(a, q)
    # N = K_r is diagonal: N x, N⁻¹ x and N⁻¹ A N⁻¹ as products with its diagonal n and 1/n, the
    # same bits as the matrix products and solves (a product with a zero adds nothing)
    n = np.diag(N)
    if s.corrections.kr_consistent_pp:
        x = np.concatenate([n * (q - qd), n * (dq - dqd)])
    else:
        x = np.concatenate([(q - qd) / n, (dq - dqd) / n])
    um = -s.K @ x
    if c == "pp_er":
        a = s.a_ctrl
        ni = 1.0 / n
        dqm, ddqm = (n * dq, n * ddq) if s.corrections.full_coupling else (dq, ddq)
        d = (((ni[:, None] * model.delta_mass_matrix(a, q)) * ni) @ ddqm
             + ((ni[:, None] * model.coriolis_matrix(a, q, dq)) * ni) @ dqm + ni * model.gravity(a, q))
        um = um + d
    elif c == "pp_sm":
        S = np.array(g.gamma_sm) * err + (err - err_prec)
        sat = np.array([_sat(S[0], g.phi_sm[0]), _sat(S[1], g.phi_sm[1])])
        um = um + np.array(g.ks_sm) * sat
    return n * um


def _reference_rate(i: int) -> np.ndarray:
    """q̇_d of exp_main.m line 112 at iteration i [rad/ms]. The report's eq. 27 prints −(1/50) sin(i/50)
    for joint 2; the code (and so every tracking log) has −0.5e-2 sin(i/50)."""
    return np.array([1e-2 * np.cos(i / 100), -0.5e-2 * np.sin(i / 50)])


def _iterate(s: _Setup, i: int, q, dq, ddq, qd, err_prec):
    """Iteration i (1-based) after its row is logged: returns (q, dq, ddq, qd, err, u, clamped)."""
    dqd = np.zeros(2)
    if s.tracking:
        dqd = _reference_rate(i)
        qd = qd + dqd * model.DT_MS
    err = qd - q
    u_law = _law(s, q, dq, ddq, qd, dqd, err, err_prec)
    clamps = not s.corrections.no_clamps
    u = np.maximum(np.minimum(model.U_LIMIT, u_law), -model.U_LIMIT) if clamps else u_law
    clamped = u != u_law
    q, dq, ddq = model.step(q, dq, u, s.a, s.Dr, clamps=clamps)
    return q, dq, ddq, qd, err, u, clamped


def simulate(s: _Setup, steps: int) -> tuple[AuthorsTable, np.ndarray, int | None]:
    """The loop of exp_main.m from q = (0, 0) at rest: ``steps`` rows, the clamp flags, and the
    first row not computed because the state left the finite numbers (None: all computed; the
    rows from there on are NaN)."""
    q = np.array(Q_START)
    dq = np.zeros(2)
    ddq = np.zeros(2)
    u = np.zeros(2)
    qd = np.array(s.goal)
    err = qd - q
    err_prec = err
    X = np.empty((steps, 12))
    clamped = np.zeros((steps, 2), dtype=bool)
    flags = np.zeros(2, dtype=bool)
    diverged = None
    with np.errstate(over="ignore", invalid="ignore"):
        for i in range(1, steps + 1):
            X[i - 1] = np.concatenate([q, dq, ddq, qd, err, u])
            clamped[i - 1] = flags
            if not np.all(np.isfinite(X[i - 1])) or np.abs(X[i - 1]).max() > DIVERGED:
                diverged = i - 1
                X[i - 1:] = np.nan
                clamped[i - 1:] = False
                break
            try:
                q, dq, ddq, qd, err, u, flags = _iterate(s, i, q, dq, ddq, qd, err_prec)
            except (ValueError, np.linalg.LinAlgError):  # Cholesky of a non-finite M
                diverged = i
                X[i:] = np.nan
                break
            err_prec = err
    clamped.setflags(write=False)
    return AuthorsTable.from_matrix(X), clamped, diverged


def _a_real(controller: str, mismatch: bool, corrections: Corrections,
            real_arm: AuthorsArm | None) -> np.ndarray | None:
    """a_r for ``controller`` under mismatch (None when it uses none)."""
    if not mismatch or controller not in USES_A_REAL:
        return None
    g0 = model.G0_SI if corrections.si_gravity else model.G0_AUTHORS
    if real_arm is not None:
        return model.coefficients(real_arm, g0, corrected_gravity=corrections.corrected_gravity)
    if corrections.corrected_gravity and controller in ("pp", "lqr"):
        # their design reads only a1 and a3 (M̄), which the gravity form does not change
        a_r = _identified_a_real()
        a_r[3:] = np.nan
        return a_r
    if corrections.corrected_gravity:
        raise UndeterminedByLogs(
            "mismatch with corrected_gravity: the authors' perturbed (m, l, d) come from MATLAB's rng(42) "
            "normrnd draw, which their logs determine only through a_r (5 coefficients for 6 parameters); "
            "pass real_arm=AuthorsArm(...) to choose one")
    a_r = _identified_a_real()
    a_r[3:] *= g0 / model.G0_AUTHORS
    return a_r


def _identified_a_real() -> np.ndarray:
    from jointlab.witness.logs import mismatch_coefficients  # logs imports this module

    return mismatch_coefficients().copy()


def _prepare(controller: str, *, experiment: str = "regulation", mismatch: bool = False,
             corrections: Corrections = Corrections(), gains: AuthorsGains = AuthorsGains(),
             arm: AuthorsArm = AuthorsArm(), real_arm: AuthorsArm | None = None,
             steps: int = 2000) -> tuple[_Setup, dict]:
    """:func:`run`'s checks and set-up: (the setup, the checked arguments); what it raises, ``run`` raises."""
    if not isinstance(steps, (int, np.integer)) or isinstance(steps, bool) or steps < 2:
        raise ConfigError(f"steps: expected an integer ≥ 2, got {steps!r}")
    for name, value, kind, expected in (
            ("corrections", corrections, Corrections, "a Corrections"),
            ("gains", gains, AuthorsGains, "an AuthorsGains"),
            ("arm", arm, AuthorsArm, "an AuthorsArm"),
            ("real_arm", real_arm, (AuthorsArm, type(None)), "an AuthorsArm or None")):
        if not isinstance(value, kind):
            raise ConfigError(f"{name}: expected {expected}, got {type(value).__name__}")
    if not isinstance(mismatch, (bool, np.bool_)):
        raise ConfigError(f"mismatch: expected true or false, got {mismatch!r}")
    s = _setup(controller, experiment, bool(mismatch), gains, arm, corrections, _a_real(controller, mismatch, corrections, real_arm))
    return s, {"experiment": experiment, "mismatch": bool(mismatch), "steps": int(steps)}


def run(controller: str, *, experiment: str = "regulation", mismatch: bool = False,
        corrections: Corrections = Corrections(), gains: AuthorsGains = AuthorsGains(),
        arm: AuthorsArm = AuthorsArm(), real_arm: AuthorsArm | None = None, steps: int = 2000) -> WitnessRun:
    """Run the authors' loop: ``controller`` (one of :data:`CONTROLLERS`) on ``experiment``
    ("regulation", "tracking" or "hold"), with their model mismatch when ``mismatch``.

    ``corrections`` changes their map toward correct physics (:class:`Corrections`; all off is
    their loop). Under mismatch the controller's coefficients are a_r identified from their logs,
    or those of ``real_arm`` when given. ``steps`` rows of 1 ms (their T = 2000).
    Returns a :class:`WitnessRun` (SI properties, ``raw`` in their units). Many runs at once:
    :func:`jointlab.witness.batch.run_many` (the same bits, stepped together)."""
    s, args = _prepare(controller, experiment=experiment, mismatch=mismatch, corrections=corrections, gains=gains,
                       arm=arm, real_arm=real_arm, steps=steps)
    table, clamped, diverged = simulate(s, args["steps"])
    return WitnessRun(controller, experiment, args["mismatch"], corrections, gains, table, clamped, diverged)


#: The difference ladder, one change at a time from the authors' map: (rung name, the field of
#: :class:`Corrections` it turns on, the controllers it touches; None: all).
LADDER = (
    ("authors", None, None),
    ("SI gravity", "si_gravity", None),
    ("SI friction", "si_friction", None),
    ("corrected gravity coefficient", "corrected_gravity", None),
    ("no clamps", "no_clamps", None),
    ("K_r-consistent pp scaling", "kr_consistent_pp", PP_FAMILY),
    ("full coupling compensation in pp_er", "full_coupling", ("pp_er",)),
)


@dataclass(frozen=True)
class Rung:
    """One rung of :func:`ladder`: the corrections so far and the run they give.

    ``run`` is None when the rung cannot be computed; ``why`` then says why. ``applies`` is False
    when the rung's change does not touch this controller (its run is the previous rung's)."""

    name: str
    corrections: Corrections
    run: WitnessRun | None
    applies: bool
    why: str = ""


def ladder(controller: str, *, experiment: str = "regulation", mismatch: bool = False,
           gains: AuthorsGains = AuthorsGains(), arm: AuthorsArm = AuthorsArm(),
           real_arm: AuthorsArm | None = None, steps: int = 2000) -> tuple[Rung, ...]:
    """The authors' loop changed one step at a time (cumulatively, in :data:`LADDER`'s order) toward
    correct physics, one :class:`Rung` per step, so that a figure computed on each rung's run shows
    which change moves it. Under mismatch without ``real_arm`` the rungs from the corrected gravity
    coefficient on are marked not computable (``run`` None, ``why``), never raised."""
    rungs: list[Rung] = []
    corrections = Corrections()
    previous: WitnessRun | None = None
    for name, flag, touches in LADDER:
        if flag is not None:
            corrections = replace(corrections, **{flag: True})
        applies = touches is None or controller in touches
        if not applies and rungs:
            rungs.append(Rung(name, corrections, previous, False, rungs[-1].why))
            continue
        try:
            previous = run(controller, experiment=experiment, mismatch=mismatch, corrections=corrections,
                           gains=gains, arm=arm, real_arm=real_arm, steps=steps)
            why = ""
        except UndeterminedByLogs as exc:
            previous, why = None, str(exc)
        rungs.append(Rung(name, corrections, previous, applies, why))
    return tuple(rungs)


def controller_torque(controller: str, q, dq, ddq, qd, dqd, err, err_prec, *, mismatch: bool = False,
                      corrections: Corrections = Corrections(), gains: AuthorsGains = AuthorsGains(),
                      arm: AuthorsArm = AuthorsArm(), real_arm: AuthorsArm | None = None) -> np.ndarray:
    """The law's torque u [kg·m²/ms²] before the clamp, for one state in the authors' units:
    q, qd, err, err_prec [rad], dq, dqd [rad/ms], ddq [rad/ms²] (each 2 numbers)."""
    s = _setup(controller, "regulation", bool(mismatch), gains, arm, corrections,
               _a_real(controller, mismatch, corrections, real_arm))
    vec = [np.asarray(v, dtype=float).reshape(2) for v in (q, dq, ddq, qd, dqd, err, err_prec)]
    return _law(s, *vec)


def loop_poles(controller: str = "pp", *, corrections: Corrections = Corrections(),
               gains: AuthorsGains = AuthorsGains(), arm: AuthorsArm = AuthorsArm()) -> np.ndarray:
    """The poles [1/ms] the law's state feedback −K x really gives each joint, on the decoupled
    joint-side model M̄ q̈ + D q̇ = u (coupling, gravity, d and the sliding term left out), as a
    (2, 2) array: row j holds joint j + 1's pair. The feedback is read off the port's own law
    (its torque at unit errors), so the scaling x = N⁻¹(q − q_d) of the authors' code is in it.
    For ``controller`` in the pole-placement family (pp, pp_er, pp_sm, lqr)."""
    if controller not in PP_FAMILY:
        raise ConfigError(f"controller: expected one of {', '.join(PP_FAMILY)}, got {controller!r}")
    s = replace(_setup(controller, "regulation", False, gains, arm, corrections, None), controller="pp")
    zero = np.zeros(2)
    G = np.empty((2, 4))
    for k in range(4):
        z = np.zeros(4)
        z[k] = 1.0
        G[:, k] = -_law(s, z[:2], z[2:], zero, zero, zero, zero, zero)  # u = −G (q − q_d, q̇ − q̇_d)
    Mbar = model.mass_matrix_bar(s.a if controller == "pp_sm" else s.a_ctrl)
    poles = np.empty((2, 2), dtype=complex)
    for j in range(2):
        m, f = Mbar[j, j], s.D[j, j]
        block = np.array([[0.0, 1.0], [-G[j, j] / m, -(f + G[j, 2 + j]) / m]])
        poles[j] = np.sort_complex(np.linalg.eigvals(block))
    return poles

"""Dynamic parameter identification: excitation, regressor, base parameters, least squares.

The joint torque of a rigid serial arm with reflected rotor inertia (armature) and viscous
friction is linear in its dynamic parameters:

    τ = Y(q, q̇, q̈) π + diag(q̈) I_a + diag(q̇) F_v,

with ``Y = pin.computeJointTorqueRegressor(model, data, q, q̇, q̈)`` of shape (n, 10·n) and, per
link, π_i = ``model.inertias[i].toDynamicParameters()`` = [m, m·c_x, m·c_y, m·c_z, I_xx, I_xy,
I_yy, I_xz, I_yz, I_zz] about the joint frame [kg, kg·m, kg·m²]. Not every combination of the
10n + 2n standard parameters changes τ: the *base* parameters β = π₁ + K_d π₂ are found by QR with
column pivoting of a regressor stacked from random states (:func:`base_parameters`), and only β
is estimated, by least squares on data from an excitation run (:func:`estimate`).

The excitation is a finite Fourier series per joint (:class:`FourierExcitation`, Swevers et al.):

    q_i(t) = c_i + Σ_{l=1..L} [a_il/(l ω_f) sin(l ω_f t) − b_il/(l ω_f) cos(l ω_f t)],

periodic in T_f = 2π/ω_f, scaled per joint to stated position, speed and acceleration limits.
It is tracked on the MuJoCo plant by an ordinary controller on the (possibly wrong) model; what
the arm actually did -- q, q̇, q̈ and the applied joint torque K_r·ctrl -- is what enters the fit
(:func:`excitation_data`). Noise-free, q̈ is MuJoCo's ``d.qacc`` after ``mj_forward`` at the logged
state and control: the continuous equation of motion at that instant, whatever integrator and
substeps the plant's ``[plant]`` table chose. A finite difference (v⁺ − v)/h of the logged rows is
not: it is the integrator's mean over the period (and with Euler, which treats damping implicitly,
not even that; stack-notes). With sensor noise and encoder quantization (:func:`measured_data`) q̇
and q̈ come from a Savitzky–Golay filter of the measured q instead, paired with the held torque
centred on the same samples (:func:`held_torque_at_samples`). Both treat the logged q as samples
of the continuous motion, which the converged default plant gives to within ``CONVERGENCE_BOUND``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin
import scipy.linalg
from scipy.signal import savgol_filter

from jointlab.errors import ConfigError, ModelError
from jointlab.arm.params import ArmParams
from jointlab.sim.references import Reference

#: Relative tolerance on |R_kk| / |R_00| of the pivoted QR of the random regressor: diagonal
#: entries below it are structural zeros (measured gap on the 2R, 5R and 7R: below 1e-13 vs above
#: 1e-4, so any value between works).
BASE_RANK_TOL = 1e-8

#: Relative tolerance on σ_k / σ_max of the excitation's base regressor: smaller singular values
#: count as unexcited directions (the data rank is below the number of base parameters).
DATA_RANK_TOL = 1e-10

#: Names of the 10 dynamic parameters of a link, in Pinocchio's order.
LINK_PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


# ---------------------------------------------------------------------------------------------
# Excitation
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FourierExcitation(Reference):
    """A finite Fourier series per joint (see the module docstring).

    Attributes:
        center: c, shape (n,) [rad].
        a, b: coefficients, shape (n, L) [rad/s] (a_il, b_il multiply sin, cos of q̇).
        base_frequency: f_f = ω_f/2π [Hz]; the trajectory repeats every 1/f_f seconds.
    """

    center: tuple[float, ...]
    a: tuple[tuple[float, ...], ...]
    b: tuple[tuple[float, ...], ...]
    base_frequency: float

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=float)
        a = np.asarray(self.a, dtype=float)
        b = np.asarray(self.b, dtype=float)
        if c.ndim != 1 or a.ndim != 2 or a.shape != b.shape or a.shape[0] != c.size:
            raise ConfigError(f"excitation: expected center (n,) and a, b (n, L), got {c.shape}, {a.shape}, {b.shape}")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ConfigError("excitation: expected finite coefficients")
        if not (math.isfinite(self.base_frequency) and self.base_frequency > 0):
            raise ConfigError(f"excitation.base_frequency: expected a frequency > 0 Hz, got {self.base_frequency!r}")
        object.__setattr__(self, "center", tuple(c.tolist()))
        object.__setattr__(self, "a", tuple(map(tuple, a.tolist())))
        object.__setattr__(self, "b", tuple(map(tuple, b.tolist())))

    @property
    def n(self) -> int:
        return len(self.center)

    @property
    def harmonics(self) -> int:
        return len(self.a[0])

    @property
    def period(self) -> float:
        """1/f_f [s]."""
        return 1.0 / self.base_frequency

    def _evaluate(self, t):
        w = 2 * math.pi * self.base_frequency * np.arange(1, self.harmonics + 1)  # (L,)
        a, b = np.asarray(self.a), np.asarray(self.b)  # (n, L)
        arg = np.outer(t, w)  # (N, L)
        s, c = np.sin(arg), np.cos(arg)
        q = np.asarray(self.center) + (s / w) @ a.T - (c / w) @ b.T
        dq = c @ a.T + s @ b.T
        ddq = (-s * w) @ a.T + (c * w) @ b.T
        return q, dq, ddq


def fourier_excitation(
    n: int,
    *,
    base_frequency: float,
    harmonics: int,
    seed: int,
    center: Any,
    amplitude: Any,
    max_speed: Any,
    max_acceleration: Any,
) -> FourierExcitation:
    """A Fourier excitation with coefficients drawn uniformly in [−1, 1] (``default_rng(seed)``),
    then scaled per joint so that |q_i − c_i| ≤ amplitude_i [rad], |q̇_i| ≤ max_speed_i [rad/s] and
    |q̈_i| ≤ max_acceleration_i [rad/s²] over a period (the binding limit is met with equality).
    A zero amplitude leaves joint i still (a degenerate excitation, for tests)."""
    from jointlab.schema.core import Count, validate_value

    harmonics = validate_value(Count, harmonics, where="excitation.harmonics")
    rng = np.random.default_rng(seed)
    a = rng.uniform(-1.0, 1.0, (n, harmonics))
    b = rng.uniform(-1.0, 1.0, (n, harmonics))
    center = np.broadcast_to(np.asarray(center, float), (n,))
    raw = FourierExcitation(tuple(center), tuple(map(tuple, a)), tuple(map(tuple, b)), float(base_frequency))
    t = np.linspace(0.0, raw.period, 4096, endpoint=False)
    s = raw.sample(t)
    limits = [np.broadcast_to(np.asarray(v, float), (n,)) for v in (amplitude, max_speed, max_acceleration)]
    peaks = [np.abs(s.q - center).max(axis=0), np.abs(s.dq).max(axis=0), np.abs(s.ddq).max(axis=0)]
    scale = np.min([lim / pk for lim, pk in zip(limits, peaks)], axis=0)  # (n,)
    return FourierExcitation(tuple(center), tuple(map(tuple, a * scale[:, None])), tuple(map(tuple, b * scale[:, None])),
                             float(base_frequency))


# ---------------------------------------------------------------------------------------------
# Regressor and parameters
# ---------------------------------------------------------------------------------------------
def parameter_names(model: pin.Model) -> list[str]:
    """Names of the standard parameters: per link the 10 of Pinocchio, then armature and friction."""
    names = [f"{model.names[j]}.{p}" for j in range(1, model.njoints) for p in LINK_PARAMETER_NAMES]
    names += [f"{model.names[j]}.armature" for j in range(1, model.njoints)]
    names += [f"{model.names[j]}.friction" for j in range(1, model.njoints)]
    return names


def standard_parameters(model: pin.Model, armature: Any, friction: Any) -> np.ndarray:
    """π = [links' dynamic parameters..., armature I_a (n) [kg·m²], viscous friction F_v (n) [N·m·s/rad]]."""
    links = [np.asarray(model.inertias[j].toDynamicParameters()) for j in range(1, model.njoints)]
    return np.concatenate(links + [np.asarray(armature, float), np.asarray(friction, float)])


def regressor(model: pin.Model, data: pin.Data, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """The stacked regressor [Y, diag(q̈), diag(q̇)] of N samples, shape (N·n, 12·n), so that the
    stacked joint torques are W π (rows: sample 0 joints 0..n-1, sample 1, ...)."""
    q, dq, ddq = (np.atleast_2d(np.asarray(x, float)) for x in (q, dq, ddq))
    nsamp, n = q.shape
    if model.nv != n or model.njoints - 1 != n:
        raise ModelError(f"regressor: the model has {model.nv} dofs and {model.njoints - 1} joints, the data {n} joints")
    W = np.zeros((nsamp * n, 12 * n))
    for k in range(nsamp):
        rows = slice(k * n, (k + 1) * n)
        W[rows, : 10 * n] = pin.computeJointTorqueRegressor(model, data, q[k], dq[k], ddq[k])
        W[rows, 10 * n : 11 * n] = np.diag(ddq[k])
        W[rows, 11 * n :] = np.diag(dq[k])
    return W


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """The base parameters β = π[independent] + K_d π[dependent] of a model's regressor.

    Attributes:
        independent: indices (into π) of the columns kept, in the order of β.
        dependent: indices of the columns that are combinations of the kept ones.
        K_d: (p, 12n − p) so that W[:, dependent] = W[:, independent] K_d.
        rank: p, the number of base parameters.
        tol: the relative tolerance on |R_kk|/|R_00| used for the rank.
        names: every standard parameter's name (see :func:`parameter_names`).
        samples, seed: the random regressor's size and seed.
    """

    independent: np.ndarray
    dependent: np.ndarray
    K_d: np.ndarray
    rank: int
    tol: float
    names: tuple[str, ...]
    samples: int
    seed: int

    def map(self, pi: np.ndarray) -> np.ndarray:
        """β of standard parameters π, shape (p,)."""
        pi = np.asarray(pi, float)
        return pi[self.independent] + self.K_d @ pi[self.dependent]

    @property
    def matrix(self) -> np.ndarray:
        """B (p, 12n) with β = B π."""
        B = np.zeros((self.rank, len(self.names)))
        B[:, self.independent] = np.eye(self.rank)
        B[:, self.dependent] = self.K_d
        return B

    def labels(self, *, threshold: float = 1e-9) -> list[str]:
        """β_k as text: the kept parameter plus its nonzero dependent combinations."""
        out = []
        for k, i in enumerate(self.independent):
            terms = [self.names[i]]
            for j, c in zip(self.dependent, self.K_d[k]):
                if abs(c) > threshold:
                    terms.append(f"{c:+.6g}·{self.names[j]}")
            out.append(" ".join(terms))
        return out


def base_parameters(
    model: pin.Model, *, samples: int = 100, seed: int = 0, tol: float = BASE_RANK_TOL,
    speed: float = 3.0, acceleration: float = 10.0,
) -> BaseParameters:
    """The base parameters of ``model`` (with armature and friction columns), by QR with column
    pivoting of a regressor stacked from ``samples`` random states: q uniform in the joint limits
    clipped to ±π [rad], q̇ uniform in ±speed [rad/s], q̈ in ±acceleration [rad/s²]."""
    rng = np.random.default_rng(seed)
    n = model.nv
    lo = np.maximum(model.lowerPositionLimit, -np.pi)
    hi = np.minimum(model.upperPositionLimit, np.pi)
    q = rng.uniform(lo, hi, (samples, n))
    dq = rng.uniform(-speed, speed, (samples, n))
    ddq = rng.uniform(-acceleration, acceleration, (samples, n))
    W = regressor(model, model.createData(), q, dq, ddq)
    _, R, perm = scipy.linalg.qr(W, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > tol * diag[0]))
    independent, dependent = perm[:rank], perm[rank:]
    K_d = scipy.linalg.solve_triangular(R[:rank, :rank], R[:rank, rank:])
    # keep β in the order of the standard parameters (stable names for reports)
    order = np.argsort(independent)
    return BaseParameters(
        independent=independent[order],
        dependent=dependent,
        K_d=K_d[order],
        rank=rank,
        tol=tol,
        names=tuple(parameter_names(model)),
        samples=samples,
        seed=seed,
    )


# ---------------------------------------------------------------------------------------------
# Data and estimation
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class IdentificationData:
    """Samples for the fit: q [rad], dq [rad/s], ddq [rad/s²], tau (joint torque) [N·m], each (N, n)."""

    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    note: str = ""

    @property
    def samples(self) -> int:
        return int(self.q.shape[0])


def excitation_data(plant: Any, traj: Any) -> IdentificationData:
    """Exact (noise-free) data of a :class:`~jointlab.sim.loop.Trajectory` run on ``plant``:
    q, q̇ as logged, q̈ = MuJoCo's ``qacc`` after ``mj_forward`` at each logged state and control,
    τ = K_r·ctrl (``qfrc_actuator``). The plant's state is restored to the last row afterwards."""
    m, d = plant.model, plant.data
    rows, n = traj.q.shape
    ddq = np.empty((rows, n))
    tau = np.empty((rows, n))
    for k in range(rows):
        d.qpos[:] = traj.q[k]
        d.qvel[:] = traj.dq[k]
        d.ctrl[:] = traj.u[k]
        mujoco.mj_forward(m, d)
        ddq[k] = d.qacc
        tau[k] = d.qfrc_actuator
    return IdentificationData(q=traj.q.copy(), dq=traj.dq.copy(), ddq=ddq, tau=tau, note="exact: logged q, q̇; MuJoCo qacc")


@dataclass(frozen=True)
class NoiseModel:
    """What the sensors add, and how derivatives are taken.

    Attributes:
        std: Gaussian noise on each q sample [rad] (>= 0).
        counts_per_rev: encoder resolution; q is rounded to multiples of 2π/counts (0: none).
        window: Savitzky–Golay window [s] for q, q̇, q̈ and τ (same filter on all, zero phase).
        polyorder: polynomial order of the filter (>= 2 for q̈).
        seed: the noise generator's seed.
    """

    std: float = 0.0
    counts_per_rev: int = 0
    window: float = 0.1
    polyorder: int = 5
    seed: int = 0

    def __post_init__(self) -> None:
        # the calibration file's [noise] section of the schema, for files and Python callers alike
        from jointlab.schema.core import validate
        from jointlab.schema.kinds import Noise

        names = ("std", "counts_per_rev", "window", "polyorder", "seed")
        checked = validate(Noise, {k: getattr(self, k) for k in names}, where="noise")
        for k in names:
            object.__setattr__(self, k, getattr(checked, k))

    def describe(self) -> str:
        parts = []
        if self.std:
            parts.append(f"σ = {self.std:g} rad")
        if self.counts_per_rev:
            parts.append(f"{self.counts_per_rev} counts/rev")
        return (", ".join(parts) or "noise-free") + f"; Savitzky–Golay {self.window:g} s, order {self.polyorder}"


def held_torque_at_samples(tau: np.ndarray) -> np.ndarray:
    """The mean of a torque held over each period (zero-order hold: τ(t) = τ_k on [t_k, t_k + dt))
    over the sample's own interval [t_k − dt/2, t_k + dt/2): (τ_{k−1} + τ_k)/2, shape of ``tau``
    (row 0 keeps τ_0). A filter of the sampled motion q(t_k) gives q̈ centred on t_k; τ_k itself
    acts from t_k on, half a period later. (Euler's discrete motion pairs τ_k with the second
    difference of q at t_k exactly, which hid this; the converged plant's motion is continuous.)"""
    tau = np.asarray(tau, float)
    out = tau.copy()
    out[1:] = 0.5 * (tau[1:] + tau[:-1])
    return out


def measured_data(traj: Any, tau: np.ndarray, dt: float, noise: NoiseModel) -> IdentificationData:
    """Data as sensors would give it: q with noise and quantization, then q, q̇, q̈ and τ all from
    the same Savitzky–Golay filter (``scipy.signal.savgol_filter``, window ``noise.window``,
    ``noise.polyorder``); half a window is dropped at each end, where the filter extrapolates.
    ``tau`` [N·m] is the torque logged per row and held over the following period; the filter
    takes it centred on the samples (:func:`held_torque_at_samples`), as q is."""
    rng = np.random.default_rng(noise.seed)
    q = np.array(traj.q, dtype=float)
    if noise.std:
        q = q + rng.normal(0.0, noise.std, q.shape)
    if noise.counts_per_rev:
        step = 2 * math.pi / noise.counts_per_rev
        q = np.round(q / step) * step
    win = int(round(noise.window / dt)) | 1
    if win <= noise.polyorder:
        raise ConfigError(f"noise.window: {noise.window:g} s is {win} samples; expected more than polyorder = {noise.polyorder}")
    if win >= q.shape[0]:
        raise ConfigError(f"noise.window: {noise.window:g} s is longer than the run ({q.shape[0]} samples)")
    kw = dict(window_length=win, polyorder=noise.polyorder, axis=0, delta=dt)
    qf = savgol_filter(q, deriv=0, **kw)
    dqf = savgol_filter(q, deriv=1, **kw)
    ddqf = savgol_filter(q, deriv=2, **kw)
    tauf = savgol_filter(held_torque_at_samples(tau), deriv=0, **kw)
    h = win // 2
    sl = slice(h, q.shape[0] - h)
    return IdentificationData(q=qf[sl], dq=dqf[sl], ddq=ddqf[sl], tau=tauf[sl], note=noise.describe())


@dataclass(frozen=True, eq=False)
class Estimate:
    """A least-squares estimate of the base parameters.

    Attributes:
        beta: β̂ (p,). residual_rms: RMS of τ − W₁β̂ per joint [N·m]. tau_rms: RMS of τ per joint.
        condition: 2-norm condition number of the base regressor W₁ (σ_max/σ_min).
        rank: numerical rank of W₁ (σ_k > :data:`DATA_RANK_TOL`·σ_max). samples: rows used / n.
        basis: the :class:`BaseParameters`.
    """

    beta: np.ndarray
    residual_rms: np.ndarray
    tau_rms: np.ndarray
    condition: float
    rank: int
    samples: int
    basis: BaseParameters = field(repr=False)


def data_regressor(model: pin.Model, basis: BaseParameters, data: IdentificationData) -> np.ndarray:
    """W₁ = W[:, independent] of the data (W₁ β = W π for every π, by construction of β)."""
    W = regressor(model, model.createData(), data.q, data.dq, data.ddq)
    return W[:, basis.independent]


def check_rank(W1: np.ndarray, needed: int, *, where: str = "excitation") -> tuple[int, float]:
    """(rank, condition number) of W₁; ConfigError giving both ranks when rank < ``needed``."""
    sv = np.linalg.svd(W1, compute_uv=False)
    rank = int(np.sum(sv > DATA_RANK_TOL * sv[0])) if sv.size and sv[0] > 0 else 0
    cond = float(sv[0] / sv[-1]) if sv.size and sv[-1] > 0 else math.inf
    if rank < needed:
        raise ConfigError(
            f"{where}: the regressor on this trajectory has rank {rank}, but the {needed} base parameters need rank "
            f"{needed} (condition number {cond:.3g}); expected a persistently exciting trajectory: move every joint, "
            "with several frequencies"
        )
    return rank, cond


def estimate(model: pin.Model, basis: BaseParameters, data: IdentificationData, *, where: str = "excitation") -> Estimate:
    """β̂ = argmin ‖τ − W₁β‖² (``numpy.linalg.lstsq``); ConfigError when W₁ is rank-deficient."""
    W1 = data_regressor(model, basis, data)
    rank, cond = check_rank(W1, basis.rank, where=where)
    tau = np.asarray(data.tau, float).ravel()
    beta, *_ = np.linalg.lstsq(W1, tau, rcond=None)
    n = data.q.shape[1]
    res = (tau - W1 @ beta).reshape(-1, n)
    return Estimate(
        beta=beta,
        residual_rms=np.sqrt(np.mean(res**2, axis=0)),
        tau_rms=np.sqrt(np.mean(data.tau**2, axis=0)),
        condition=cond,
        rank=rank,
        samples=data.samples,
        basis=basis,
    )


def relative_errors(beta_hat: np.ndarray, beta_true: np.ndarray) -> np.ndarray:
    """|β̂ − β| / |β| per parameter, with |β| floored at 1e-6·‖β‖∞ (parameters that are truly 0
    are measured against the largest one)."""
    floor = 1e-6 * float(np.max(np.abs(beta_true)))
    return np.abs(beta_hat - beta_true) / np.maximum(np.abs(beta_true), floor)


# ---------------------------------------------------------------------------------------------
# Realization of a planar chain
# ---------------------------------------------------------------------------------------------
def planar_grouping(model: pin.Model, lengths: Any) -> tuple[np.ndarray, list[str]]:
    """G (5n − 1, 12n) and names of the physical base parameters of a planar chain whose hinges
    turn about the link frames' y axis (as :mod:`jointlab.arm.urdf` writes them), link j's next joint at
    (l_j, 0, 0). With MR_{j+1} = Σ_{k>j} m_k, the classical grouping is

        ZZR_j = I_yy,j + l_j² MR_{j+1} (+ I_a,1 for j = 1),  MXR_j = m c_x,j + l_j MR_{j+1},
        MZR_j = m c_z,j,  I_a,j (j ≥ 2),  F_v,j,

    I_yy about the joint frame; the armature of joint 1 is indistinguishable from link 1's
    inertia, since both multiply q̈₁ alone."""
    n = model.nv
    lengths = np.asarray(lengths, float)
    cols = len(parameter_names(model))
    rows: list[np.ndarray] = []
    names: list[str] = []

    def idx(j: int, p: str) -> int:
        return 10 * j + LINK_PARAMETER_NAMES.index(p)

    for j in range(n):
        zz, mx, mz = np.zeros(cols), np.zeros(cols), np.zeros(cols)
        zz[idx(j, "Iyy")] = 1.0
        mx[idx(j, "mcx")] = 1.0
        mz[idx(j, "mcz")] = 1.0
        for k in range(j + 1, n):
            zz[idx(k, "m")] = lengths[j] ** 2
            mx[idx(k, "m")] = lengths[j]
        if j == 0:
            zz[10 * n] = 1.0
        rows += [zz, mx, mz]
        names += [f"ZZR{j + 1}" + (" (+ armature1)" if j == 0 else ""), f"MXR{j + 1}", f"MZR{j + 1}"]
    for j in range(1, n):
        r = np.zeros(cols)
        r[10 * n + j] = 1.0
        rows.append(r)
        names.append(f"armature{j + 1}")
    for j in range(n):
        r = np.zeros(cols)
        r[11 * n + j] = 1.0
        rows.append(r)
        names.append(f"Fv{j + 1}")
    return np.array(rows), names


def planar_transform(model: pin.Model, basis: BaseParameters, lengths: Any) -> tuple[np.ndarray, list[str]]:
    """T with φ = T β, φ the planar grouped parameters of :func:`planar_grouping`; checks that the
    grouping spans exactly the base parameters (ModelError otherwise)."""
    G, names = planar_grouping(model, lengths)
    B = basis.matrix
    if G.shape[0] != basis.rank:
        raise ModelError(f"planar realization: {G.shape[0]} grouped parameters but {basis.rank} base parameters; "
                         "the arm is not a planar chain about y")
    T = G @ np.linalg.pinv(B)
    miss = float(np.max(np.abs(T @ B - G)))
    if miss > 1e-8 * max(1.0, float(np.max(np.abs(G)))):
        raise ModelError(f"planar realization: the grouped parameters are not functions of the base ones (miss {miss:.3g})")
    return T, names


@dataclass(frozen=True, eq=False)
class Realization:
    """A physical planar arm with given base parameters.

    Attributes:
        params: the ArmParams (kinematics as given, masses/COM/inertias/drives from β).
        phi: the grouped parameters it was built from; names: their names.
        notes: what had to be chosen or dropped (free parameters, clipped values).
    """

    params: ArmParams
    phi: np.ndarray
    names: list[str]
    notes: list[str]


#: Smallest link inertia about its COM a realization may have, as a fraction of its ZZ about the joint.
MIN_INERTIA_FRACTION = 1e-3


def realize_planar(phi: np.ndarray, prior: ArmParams, lengths: Any) -> Realization:
    """One physical :class:`ArmParams` with grouped parameters ``phi`` (:func:`planar_grouping`).

    Link lengths are the given (known) kinematics; gear ratios and gravity are the prior's. The
    grouping leaves one mass per link and the split of ZZR₁ between link 1 and joint 1's armature
    free: they are taken from ``prior`` (the model one started from), raised where needed so that
    every COM lies on its link (0 ≤ d ≤ l) and every inertia about the COM is positive. Any choice
    within the same base class gives the same M(q), C(q, q̇), g(q) and friction. The off-axis first
    moments MZR_j, zero for an arm whose COMs lie on the link axes, cannot be represented by
    ArmParams and are dropped (their values are in the notes). Negative identified armature or
    friction (noise) is clipped to 0, with a note.
    """
    n = prior.n
    lengths = np.asarray(lengths, float)
    phi = np.asarray(phi, float)
    kr = np.asarray(prior.gear_ratios)
    zz, mx, mz = phi[0:3 * n:3], phi[1:3 * n:3], phi[2:3 * n:3]
    arm = np.concatenate([[np.nan], phi[3 * n : 4 * n - 1]])
    fv = phi[4 * n - 1 :]
    notes = [f"link lengths {lengths.tolist()} m taken as known (kinematic calibration is a separate procedure)"]
    notes.append("off-axis first moments MZR = [" + ", ".join(f"{v:.3g}" for v in mz) + "] kg·m dropped "
                 "(ArmParams puts each COM on its link axis)")
    rotors = np.asarray(prior.rotor_inertias, float).copy()
    for j in range(1, n):
        if arm[j] < 0:
            notes.append(f"armature{j + 1} = {arm[j]:.3g} kg·m² clipped to 0")
        rotors[j] = max(arm[j], 0.0) / kr[j] ** 2
    friction = np.maximum(fv, 0.0)
    for j in np.flatnonzero(fv < 0):
        notes.append(f"Fv{j + 1} = {fv[j]:.3g} N·m·s/rad clipped to 0")
    try:
        masses, coms, inertias, a1, more = _realize_links(zz, mx, lengths, prior, minimal=False)
    except ModelError:
        masses, coms, inertias, a1, more = _realize_links(zz, mx, lengths, prior, minimal=True)
        more.insert(0, "the prior's masses leave no physical realization; every mass set to 1.01 x its lower bound")
    notes += more
    rotors[0] = a1 / kr[0] ** 2
    notes.append("free parameters (one mass per link, joint 1's armature vs link 1's inertia) from the prior model")
    params = prior.replace(
        masses=tuple(masses), lengths=tuple(lengths), com_offsets=tuple(coms), inertias=tuple(inertias),
        viscous_friction=tuple(friction), rotor_inertias=tuple(rotors),
    )
    _, names = planar_grouping(pin.buildModelFromXML(_urdf(params)), lengths)
    return Realization(params=params, phi=phi, names=names, notes=notes)



def _realize_links(zz, mx, lengths, prior: ArmParams, *, minimal: bool):
    """Masses, COM offsets, inertias about the COM, and joint 1's armature, outermost link first."""
    n = len(lengths)
    masses, coms, inertias = np.zeros(n), np.zeros(n), np.zeros(n)
    notes: list[str] = []
    a1 = 0.0
    beyond = 0.0  # MR_{j+1}
    for j in reversed(range(n)):
        mx_j = mx[j] - lengths[j] * beyond
        zz_j = zz[j] - lengths[j] ** 2 * beyond  # about joint j; for j = 0 still with armature 1
        if mx_j < 0:
            raise ModelError(f"planar realization: link {j + 1}'s first moment is {mx_j:.6g} kg·m < 0 with the masses beyond it; "
                             "its COM would lie behind its joint, which ArmParams cannot represent")
        if zz_j <= 0:
            raise ModelError(f"planar realization: link {j + 1}'s inertia about its joint is {zz_j:.6g} kg·m² <= 0")
        lo = max(mx_j / lengths[j], mx_j**2 / (zz_j * (1 - MIN_INERTIA_FRACTION)), 1e-9)
        m = lo * 1.01 if minimal else float(prior.masses[j])
        if m < lo:
            notes.append(f"masses[{j}] raised from the prior's {m:.6g} to {lo * 1.01:.6g} kg to keep the COM on the link and I > 0")
            m = lo * 1.01
        masses[j] = m
        coms[j] = min(mx_j / m, lengths[j])
        rest = zz_j - m * coms[j] ** 2  # I_j (+ armature 1 for j = 0)
        if j == 0:
            a1 = min(float(prior.armature[0]), 0.5 * rest)
            if a1 < float(prior.armature[0]):
                notes.append(f"armature1 lowered from the prior's {float(prior.armature[0]):.6g} to {a1:.6g} kg·m² to keep I1 > 0")
            rest -= a1
        inertias[j] = rest
        beyond += m
    return masses, coms, inertias, a1, notes

def _urdf(params: ArmParams) -> str:
    from jointlab.arm.urdf import arm_urdf

    return arm_urdf(params)


def planar_model(lengths: Any) -> pin.Model:
    """A Pinocchio model with the planar kinematics ``lengths`` [m] (inertial values irrelevant:
    the regressor depends on the kinematics only)."""
    lengths = tuple(float(v) for v in lengths)
    return pin.buildModelFromXML(_urdf(ArmParams.planar(len(lengths), lengths=lengths, com_offsets=tuple(0.5 * v for v in lengths))))


def planar_true_parameters(params: ArmParams) -> np.ndarray:
    """π of a planar arm (the plant's true parameters, mapped the way the regressor sees them)."""
    model = pin.buildModelFromXML(_urdf(params))
    return standard_parameters(model, params.armature, params.viscous_friction)

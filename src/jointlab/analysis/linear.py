"""The linear sampled-data model of one row: controller, plant options and operating point.

The loop of :mod:`jointlab.sim.loop` runs, every control period T [s]: measure the state at t_k,
compute the command, apply the command of ``delay_periods`` periods ago, hold it over the period
while MuJoCo integrates. Linearized at a rest point (q*, 0) that loop is a discrete LTI system,
built here with python-control from five blocks, each read from the public calls of the code it
models:

* **plant** (continuous): MuJoCo's own model at (q*, 0): M(q*) from ``mj_fullM``, and the
  Jacobians of the passive minus bias force (gravity ∂g/∂q, the joints' viscous friction, an
  elastic drive's spring and damper) by central differences of ``mj_forward``; the input is the
  motor torque through the actuators' gear. The rotor inertia K_r²J_m is the joints' armature,
  or the rotor's own degree of freedom where the joint is elastic. Zero-order hold at T
  (``control.c2d(..., 'zoh')``): the torque is held over the period, as the loop holds it.
* **sensors**: the encoder reads the link (rigid) or the rotor (elastic, as
  :class:`~jointlab.plant.chain.Chain` measures it). With ``velocity = "difference"`` the speed
  is :class:`~jointlab.plant.sensors.Sensors`' filter: v_k = v_{k−1} + α[(y_k − y_{k−1})/T − v_{k−1}],
  α = 1 − exp(−2π f_c T) (α = 1 without a cutoff). Quantization and noise are left out.
* **law**: the controller's torque as a function of the measured (q, q̇), differentiated by
  central differences of :meth:`Controller.compute` at the rest point (exact for the affine laws:
  pd, pp, lqr; the local Jacobian of fbl's and pd_g's model terms), plus the law's own states:
  pid's integral (the torque uses ∫e before the period's increment, as
  :func:`jointlab.control.kernels.integrate_clamped`), and the measured-acceleration filter of
  pp_dr (and lqr, pp_sm with d̂ on the measured q̈): â_k = â_{k−1} + α_c[(q̇_k − q̇_{k−1})/T − â_{k−1}],
  whose torque is K_r⁻¹(M̂(q*) − M̄) â (the d̂ of :mod:`jointlab.control.pp_dr`). A user's law with
  hidden states of its own is seen through ``compute`` as static.
* **delay**: d periods, z⁻ᵈ on each motor torque (d·n shift-register states).

Torque limits, the torque-speed line and dry friction are left out (they are not linear).
Everything is joint side, SI: q [rad], torque [N·m] (the input is the motor torque τ_m).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Any, Sequence

import mujoco
import numpy as np
from threadpoolctl import threadpool_limits

from jointlab.control.base import Controller
from jointlab.errors import ConfigError
from jointlab.plant.mujoco_plant import Plant
from jointlab.plant.options import PlantOptions

#: BLAS threads for the loop's eigenvalues: a delayed loop's matrix is a few hundred states, where
#: threads only contend (on a shared 2-core machine a 400-state eig took 8 s on 2+ threads, 0.2 s on 1).
EIG_THREADS = 1

#: Relative step of the central differences (positions [rad], velocities [rad/s]).
FD_STEP = 1e-6
#: Newton iterations and tolerance [N·m] of the rest-point solve.
REST_ITERATIONS, REST_TOLERANCE = 50, 1e-9
#: The largest relative change of the loop's matrix along the way from a start to the rest point
#: for the start to count as inside the linear region (see :attr:`LinearLoop.start_linear`).
LINEAR_REGION = 0.1


@dataclass(frozen=True)
class RestPoint:
    """Where a regulation loop settles: the static equilibrium of the law and the arm.

    Attributes:
        q: link positions [rad], (n,). q_meas: what the encoder reads there (the rotor, joint side,
            when elastic) [rad]. qpos: MuJoCo's full position vector (rotors included) [rad].
        tau_m: the motor torque that holds it [N·m], (n,). q_d: the reference [rad].
        offset: max |q_d − q_meas| [rad] (pd's gravity offset; about 0 for laws that compensate).
    """

    q: np.ndarray
    q_meas: np.ndarray
    qpos: np.ndarray
    tau_m: np.ndarray
    q_d: np.ndarray
    offset: float


@dataclass(frozen=True)
class Margins:
    """Loop-at-a-time margins at the plant input (each joint's loop broken, the others closed).

    Attributes:
        gain: upper gain margin per joint, the smallest factor > 1 at a phase crossover of
            python-control's ``stability_margins`` (``returnall``); inf if none. gain_lower: the
            largest factor < 1 (a loop that gravity makes open-loop unstable needs at least that
            much gain), 0 if none. phase: phase margin [deg] and crossover: its gain-crossover
            frequency [rad/s], at the crossover with the shortest delay margin; delay: that delay
            margin, phase / crossover [s] (negative: the loop is unstable already);
            delay_periods: the same in control periods. The ``min_*`` values are the smallest
            over the joints. Classical margins judge the closed loop only when the broken loop is
            itself stable; the spectral radius of :class:`LinearLoop` always does.
    """

    gain: tuple[float, ...]
    gain_lower: tuple[float, ...]
    phase: tuple[float, ...]
    crossover: tuple[float, ...]
    delay: tuple[float, ...]
    delay_periods: tuple[float, ...]

    @property
    def min_gain(self) -> float:
        return min(self.gain)

    @property
    def min_delay(self) -> float:
        return min(self.delay)


@dataclass(frozen=True)
class LinearLoop:
    """The discrete closed loop of one row, linearized at its rest point.

    Attributes:
        closed_loop: python-control StateSpace, sampling time ``dt``: input a motor-torque
            disturbance at the plant input [N·m] (n), outputs the raw encoder reading and speed
            (q, q̇ of the link or rotor, joint side) [rad, rad/s] (2n).
        poles: its eigenvalues (complex, z-plane). spectral_radius: max |pole|; stable iff < 1.
        growth_per_second: ln(spectral radius)/dt [1/s] (negative when stable), comparable with
            :func:`jointlab.analysis.stability`'s measured rate.
        margins: loop-at-a-time gain, phase and delay margins (None when not asked).
        dt: control period [s]. delay_periods: d. rest: the operating point (:class:`RestPoint`).
        continuous_poles: the eigenvalues of the same plant and law without sampling (continuous
            feedback, no delay, exact velocity) [1/s], for comparison.
        start: the start pose checked [rad] (None when none was given); start_variation: the
            largest relative change of the closed-loop matrix (A_cl(q) − A_cl(q*), over ‖A_cl(q*) − I‖)
            along the straight way from q* to the start; start_radius: the largest spectral radius
            met along it; start_linear: variation ≤ :data:`LINEAR_REGION` and the radius on the
            same side of 1 all the way (a start outside it leaves the linear region).
    """

    closed_loop: Any
    poles: np.ndarray
    spectral_radius: float
    growth_per_second: float
    margins: Margins | None
    dt: float
    delay_periods: int
    rest: RestPoint
    continuous_poles: np.ndarray
    start: np.ndarray | None = None
    start_variation: float | None = None
    start_radius: float | None = None
    start_linear: bool | None = None

    @property
    def stable(self) -> bool:
        return bool(self.spectral_radius < 1.0)


# --- the plant ------------------------------------------------------------------------------------
def measured_addresses(plant: Plant) -> np.ndarray:
    """qpos/qvel addresses the encoder reads: the rotors of an elastic drive, else the links."""
    return np.asarray(plant.rotor_adr if plant.rotor_adr is not None else plant.link_adr)


def _check_hinges(plant: Plant) -> None:
    if plant.model.nq != plant.model.nv:
        raise ConfigError(f"plant: the linear model needs hinge joints only (nq = nv), got nq = {plant.model.nq}, nv = {plant.model.nv}")


def _forces(model, data, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Passive minus bias force [N·m] at (qpos, qvel), no actuation: what M q̈ equals unactuated."""
    data.qpos[:] = qpos
    data.qvel[:] = qvel
    data.ctrl[:] = 0.0
    mujoco.mj_forward(model, data)
    return data.qfrc_passive - data.qfrc_bias


def plant_continuous(plant: Plant, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the plant linearized at (qpos, 0): state (qpos − qpos*, qvel) (2nv), input τ_m (n).

    A = [[0, I], [M⁻¹ ∂F/∂qpos, M⁻¹ ∂F/∂qvel]], B = [0; M⁻¹ ∂qfrc_actuator/∂ctrl], with
    F = qfrc_passive − qfrc_bias from a private MjData (the plant's own is left as it was).
    """
    _check_hinges(plant)
    model = plant.model
    data = mujoco.MjData(model)
    nv, nu = model.nv, model.nu
    qpos = np.asarray(qpos, dtype=float)
    zero = np.zeros(nv)
    dF_dq, dF_dv = np.zeros((nv, nv)), np.zeros((nv, nv))
    for j in range(nv):
        h = FD_STEP * max(1.0, abs(qpos[j]))
        e = np.zeros(nv)
        e[j] = h
        dF_dq[:, j] = (_forces(model, data, qpos + e, zero) - _forces(model, data, qpos - e, zero)) / (2 * h)
        e[j] = FD_STEP
        dF_dv[:, j] = (_forces(model, data, qpos, e) - _forces(model, data, qpos, -e)) / (2 * FD_STEP)
    _forces(model, data, qpos, zero)
    M = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, M)
    act = actuator_matrix(plant)
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((nv, nv)), np.eye(nv)], [Minv @ dF_dq, Minv @ dF_dv]])
    B = np.vstack([np.zeros((nv, nu)), Minv @ act])
    return A, B


def plant_statics(plant: Plant, qpos: np.ndarray) -> np.ndarray:
    """Passive minus bias force at rest (qvel = 0) [N·m], (nv,): −g(q) plus any spring torque."""
    data = mujoco.MjData(plant.model)
    return _forces(plant.model, data, np.asarray(qpos, float), np.zeros(plant.model.nv)).copy()


def actuator_matrix(plant: Plant) -> np.ndarray:
    """∂qfrc_actuator/∂ctrl (nv, n): the gear of each motor on its joint (or rotor)."""
    model = plant.model
    data = mujoco.MjData(model)
    out = np.zeros((model.nv, model.nu))
    for a in range(model.nu):
        data.ctrl[:] = 0.0
        data.ctrl[a] = 1.0
        mujoco.mj_forward(model, data)
        out[:, a] = data.qfrc_actuator
    return out


# --- the law --------------------------------------------------------------------------------------
def law_torque(controller: Controller, q_meas: np.ndarray, dq_meas: np.ndarray, q_d: np.ndarray) -> np.ndarray:
    """The controller's motor torque [N·m] from a fresh start for a measured state, regulating to q_d."""
    zero = np.zeros(controller.n)
    return controller.compute(0.0, q_meas, dq_meas, q_d, zero, zero)


def law_jacobian(controller: Controller, q_meas: np.ndarray, q_d: np.ndarray) -> np.ndarray:
    """∂τ_m/∂(q, q̇) of the law at (q_meas, 0) by central differences, (n, 2n)."""
    n = controller.n
    out = np.zeros((n, 2 * n))
    x0 = np.concatenate([np.asarray(q_meas, float), np.zeros(n)])
    for j in range(2 * n):
        h = FD_STEP * max(1.0, abs(x0[j]))
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        out[:, j] = (law_torque(controller, xp[:n], xp[n:], q_d) - law_torque(controller, xm[:n], xm[n:], q_d)) / (2 * h)
    return out


def has_integrator(controller: Controller) -> bool:
    """Whether the law integrates the error (pid): its rest point then reads q_d exactly."""
    from jointlab.control.pid import PID

    return isinstance(controller, PID) and bool(np.any(controller.ki > 0))


def acceleration_filter(controller: Controller) -> tuple[float, np.ndarray] | None:
    """(α_c, K_r⁻¹(M̂ − M̄) factor source) for laws whose d̂ uses the measured q̈, else None."""
    from jointlab.control.pp_dr import PolePlacementDR

    if not isinstance(controller, PolePlacementDR) or controller.acceleration != "measured":
        return None
    if not getattr(controller, "reject", True):
        return None
    return float(controller.alpha), np.asarray(controller.m_bar_total, dtype=float)


def _static(D: np.ndarray, dt: float):
    import control
    return control.ss(np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)), D, dt)


def law_system(controller: Controller, q_meas: np.ndarray, q_d: np.ndarray, dt: float):
    """The law as a discrete system from the measured (q, q̇) (2n) to τ_m (n), at period dt."""
    import control
    n = controller.n
    D = law_jacobian(controller, q_meas, q_d)
    if has_integrator(controller):
        # u_k = ... + (K_i/K_r) I_k,  I_{k+1} = I_k + T (q_d − q_k): in deviations, −T q_k
        ki = np.diag(np.asarray(controller.ki, float) / controller.gear)
        A, B = np.eye(n), np.hstack([-dt * np.eye(n), np.zeros((n, n))])
        return control.ss(A, B, ki, D, dt)
    filt = acceleration_filter(controller)
    if filt is not None:
        a, m_bar = filt
        K = (controller.model.mass_matrix(q_meas) - np.diag(m_bar)) / controller.gear[:, None]
        Z, I = np.zeros((n, n)), np.eye(n)
        # states (q̇_{k−1}, â_{k−1}); â_k = (1 − a) â_{k−1} + (a/T)(q̇_k − q̇_{k−1}); τ += K â_k
        A = np.block([[Z, Z], [-(a / dt) * I, (1 - a) * I]])
        B = np.block([[Z, I], [Z, (a / dt) * I]])
        C = K @ np.hstack([-(a / dt) * I, (1 - a) * I])
        Dd = D + np.hstack([Z, (a / dt) * K])
        return control.ss(A, B, C, Dd, dt)
    return _static(D, dt)


def sensor_system(options: PlantOptions, n: int, dt: float):
    """The measurement from the raw reading (q, q̇) (2n) to what the law reads (2n), period dt."""
    import control
    if options.velocity != "difference":
        return _static(np.eye(2 * n), dt)
    fc = options.velocity_cutoff_hz
    a = 1.0 if fc is None else -math.expm1(-2.0 * math.pi * fc * dt)
    Z, I = np.zeros((n, n)), np.eye(n)
    # states (y_{k−1}, v_{k−1}); v_k = (1 − a) v_{k−1} + (a/T)(y_k − y_{k−1}); q̇ input unused
    A = np.block([[Z, Z], [-(a / dt) * I, (1 - a) * I]])
    B = np.block([[I, Z], [(a / dt) * I, Z]])
    C = np.block([[Z, Z], [-(a / dt) * I, (1 - a) * I]])
    D = np.block([[I, Z], [(a / dt) * I, Z]])
    return control.ss(A, B, C, D, dt)


def delay_system(d: int, n: int, dt: float):
    """z⁻ᵈ on each of n channels (d·n states), period dt."""
    import control
    if d == 0:
        return _static(np.eye(n), dt)
    N = d * n
    A = np.zeros((N, N))
    A[n:, :-n] = np.eye(N - n)  # register i+1 takes register i
    B = np.zeros((N, n))
    B[:n] = np.eye(n)
    C = np.zeros((n, N))
    C[:, -n:] = np.eye(n)
    return control.ss(A, B, C, np.zeros((n, n)), dt)


# --- the rest point -------------------------------------------------------------------------------
def rest_point(controller: Controller, plant: Plant, q_d: Sequence[float], *, guess: Sequence[float] | None = None) -> RestPoint:
    """The static equilibrium of ``controller`` regulating ``plant`` to ``q_d`` [rad].

    Solves, by Newton's method on MuJoCo's positions (rotors included), the plant at rest under
    the law's torque at zero speed: passive − bias + gear·τ_m(q_meas, 0) = 0 (for pd:
    K_r·τ_m = K_p e = g(q)); for a law with an integrator the reading is q_d instead and τ_m is
    unknown. ConfigError when no equilibrium is found (a law too weak to hold the arm).
    """
    _check_hinges(plant)
    n, nv = controller.n, plant.model.nv
    q_d = np.asarray(q_d, dtype=float)
    if q_d.shape != (n,) or not np.all(np.isfinite(q_d)):
        raise ConfigError(f"q_d: expected {n} finite joint positions [rad], got {q_d.tolist()!r}")
    meas = measured_addresses(plant)
    gear = actuator_matrix(plant)
    qpos = plant.model.qpos0.copy()
    start = q_d if guess is None else np.asarray(guess, float)
    qpos[plant.link_adr] = start
    if plant.rotor_adr is not None:
        qpos[plant.rotor_adr] = start
    integ = has_integrator(controller)
    x = np.concatenate([qpos, np.zeros(n)]) if integ else qpos.copy()

    def residual(x: np.ndarray) -> np.ndarray:
        if integ:
            p, u = x[:nv], x[nv:]
            return np.concatenate([plant_statics(plant, p) + gear @ u, p[meas] - q_d])
        u = law_torque(controller, x[meas], np.zeros(n), q_d)
        return plant_statics(plant, x) + gear @ u

    r = residual(x)
    for _ in range(REST_ITERATIONS):
        if np.max(np.abs(r)) < REST_TOLERANCE * max(1.0, float(np.max(np.abs(gear)))):
            break
        J = np.zeros((x.size, x.size))
        for j in range(x.size):
            h = FD_STEP * max(1.0, abs(x[j]))
            e = np.zeros(x.size)
            e[j] = h
            J[:, j] = (residual(x + e) - residual(x - e)) / (2 * h)
        try:
            step = np.linalg.solve(J, -r)
        except np.linalg.LinAlgError:
            raise ConfigError(f"rest point: the equilibrium of {controller.name} at q_d = {q_d.tolist()} is singular") from None
        lim = 0.5  # [rad] at most per iteration: Newton on gravity's sine stays in its basin
        big = float(np.max(np.abs(step[:nv])))
        x = x + (step * (lim / big) if big > lim else step)
        r = residual(x)
    if not np.all(np.isfinite(r)) or np.max(np.abs(r)) > 1e-6 * max(1.0, float(np.max(np.abs(gear)))):
        raise ConfigError(f"rest point: no static equilibrium of {controller.name} found near q_d = {q_d.tolist()} "
                          f"(residual {float(np.max(np.abs(r))):.3g} N·m); expected a law that holds the arm")
    qpos = x[:nv].copy()
    tau = x[nv:].copy() if integ else law_torque(controller, qpos[meas], np.zeros(n), q_d)
    q_meas = qpos[meas].copy()
    return RestPoint(q=qpos[plant.link_adr].copy(), q_meas=q_meas, qpos=qpos, tau_m=tau, q_d=q_d.copy(),
                     offset=float(np.max(np.abs(q_d - q_meas))))


# --- the loop -------------------------------------------------------------------------------------
def _matrices(sys) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    return np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C), np.asarray(sys.D)


def assemble(controller: Controller, plant: Plant, options: PlantOptions, qpos: np.ndarray, q_d: np.ndarray):
    """(closed loop, open loop −H·P) at period ``options.control_period``: python-control systems."""
    import control
    dt = options.control_period
    n, nv = controller.n, plant.model.nv
    A, B = plant_continuous(plant, qpos)
    meas = measured_addresses(plant)
    C = np.zeros((2 * n, 2 * nv))
    C[np.arange(n), meas] = 1.0
    C[n + np.arange(n), nv + meas] = 1.0
    P = control.c2d(control.ss(A, B, C, np.zeros((2 * n, n))), dt, "zoh")
    H = delay_system(options.delay_periods, n, dt) * law_system(controller, qpos[meas], q_d, dt) * sensor_system(options, n, dt)
    closed = control.feedback(P, H, sign=1)
    return closed, -1 * (H * P), (A, B, C)


def continuous_poles(controller: Controller, plant: Plant, qpos: np.ndarray, q_d: np.ndarray,
                     plant_abc: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Poles [1/s] of the plant under the law's static Jacobian, continuous, exact speed, no delay
    (``plant_abc``: the continuous plant's (A, B, C) when already at hand)."""
    meas = measured_addresses(plant)
    if plant_abc is None:
        A, B = plant_continuous(plant, qpos)
        nv, n = plant.model.nv, controller.n
        C = np.zeros((2 * n, 2 * nv))
        C[np.arange(n), meas] = 1.0
        C[n + np.arange(n), nv + meas] = 1.0
    else:
        A, B, C = plant_abc
    D = law_jacobian(controller, qpos[meas], q_d)
    return eigenvalues(A + B @ D @ C)


def margins_of(open_loop, n: int, dt: float) -> Margins:
    """Loop-at-a-time margins of the open loop L (n×n, negative-feedback convention, D = 0)."""
    import control
    A, B, C, _ = _matrices(open_loop)
    gains, lowers, phases, cross, delays = [], [], [], [], []
    for j in range(n):
        o = [i for i in range(n) if i != j]
        Aj = A - B[:, o] @ C[o, :] if o else A
        Lj = control.ss(Aj, B[:, [j]], C[[j], :], np.zeros((1, 1)), dt)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # its note that it falls back to the 'frd' method
            gm, pm, _sm, _wpc, wgc, _wms = control.stability_margins(Lj, returnall=True)
        gm = np.atleast_1d(np.asarray(gm, float))
        upper, lower = gm[gm > 1.0], gm[(gm < 1.0) & (gm > 0.0)]
        gains.append(float(upper.min()) if upper.size else math.inf)
        lowers.append(float(lower.max()) if lower.size else 0.0)
        pm, wgc = np.atleast_1d(np.asarray(pm, float)), np.atleast_1d(np.asarray(wgc, float))
        ok = np.isfinite(pm) & np.isfinite(wgc) & (wgc > 0)
        if ok.any():  # the crossover whose phase margin lasts the shortest delay (a negative one: unstable)
            d = np.radians(pm[ok]) / wgc[ok]
            i = int(np.argmin(np.where(d >= 0, d, -np.inf) if (d < 0).any() else d))
            phases.append(float(pm[ok][i]))
            cross.append(float(wgc[ok][i]))
            delays.append(float(d[i]))
        else:
            phases.append(math.inf)
            cross.append(math.nan)
            delays.append(math.inf)
    return Margins(tuple(gains), tuple(lowers), tuple(phases), tuple(cross), tuple(delays), tuple(d / dt for d in delays))


def eigenvalues(A: np.ndarray) -> np.ndarray:
    """Eigenvalues of a loop matrix (on :data:`EIG_THREADS` BLAS threads)."""
    A = np.asarray(A)
    if not A.size:
        return np.zeros(0, complex)
    with threadpool_limits(limits=EIG_THREADS):
        return np.linalg.eigvals(A)


def spectral_radius(sys) -> float:
    w = eigenvalues(sys.A)
    return float(np.max(np.abs(w))) if w.size else 0.0


def linear_loop(controller: Controller, plant: Plant, *, q_d: Sequence[float], options: PlantOptions | None = None,
                q_op: Sequence[float] | None = None, start: Sequence[float] | None = None,
                margins: bool = True) -> LinearLoop:
    """The linear sampled-data model of ``controller`` on ``plant`` regulating to ``q_d`` [rad].

    Args:
        controller: a built controller; its control period must be the options' ``control_period``.
        plant: the MuJoCo plant (its model: the arm, the elastic drives, a payload).
        q_d: the constant reference [rad], (n,).
        options: the sampled-data settings (control period, delay, velocity filter); default the
            plant's own. Their elastic settings must be the plant model's.
        q_op: the link pose to linearize at [rad]; default the rest point (:func:`rest_point`),
            where the loop actually settles (pd rests at its gravity offset).
        start: a start pose [rad] to check against the linear region (see :class:`LinearLoop`).
        margins: compute the loop-at-a-time margins (python-control ``stability_margins``).
    """
    options = plant.options if options is None else options
    if not isinstance(controller, Controller):
        raise ConfigError(f"controller: expected a built Controller, got {type(controller).__name__}")
    if controller.n != plant.n:
        raise ConfigError(f"controller: has {controller.n} joints, the plant {plant.n}")
    if options.elastic != plant.options.elastic or options.joint_stiffness != plant.options.joint_stiffness:
        raise ConfigError("options: the elastic drives (joint_stiffness) must be the plant model's; rebuild the plant")
    if not math.isclose(controller.dt, options.control_period, rel_tol=1e-12):
        raise ConfigError(f"controller: designed for a period of {controller.dt:g} s, the options run it every "
                          f"{options.control_period:g} s; expected the same period")
    q_d = np.asarray(q_d, dtype=float)
    rest = rest_point(controller, plant, q_d, guess=q_op)
    if q_op is not None:  # linearize at the given pose instead, the rotors where the springs hold it
        rest = _at_pose(controller, plant, rest, np.asarray(q_op, float))
    closed, open_loop, abc = assemble(controller, plant, options, rest.qpos, q_d)
    poles = eigenvalues(closed.A)
    rho = float(np.max(np.abs(poles)))
    dt = options.control_period
    out = dict(closed_loop=closed, poles=poles, spectral_radius=rho,
               growth_per_second=(math.log(rho) / dt if rho > 0 else -math.inf),
               margins=margins_of(open_loop, controller.n, dt) if margins else None, dt=dt,
               delay_periods=options.delay_periods, rest=rest,
               continuous_poles=continuous_poles(controller, plant, rest.qpos, q_d, abc))
    if start is not None:
        out.update(_linear_region(controller, plant, options, rest, q_d, np.asarray(start, float), closed, rho))
    return LinearLoop(**out)


def _at_pose(controller: Controller, plant: Plant, rest: RestPoint, q: np.ndarray) -> RestPoint:
    """``rest`` moved to link pose q (rotors shifted with the links, springs as at rest)."""
    qpos = rest.qpos.copy()
    shift = q - rest.q
    qpos[plant.link_adr] = q
    if plant.rotor_adr is not None:
        qpos[plant.rotor_adr] = rest.qpos[plant.rotor_adr] + shift
    q_meas = qpos[measured_addresses(plant)]
    return dataclasses.replace(rest, q=q.copy(), qpos=qpos, q_meas=q_meas.copy(),
                               offset=float(np.max(np.abs(rest.q_d - q_meas))))


def _linear_region(controller, plant, options, rest, q_d, start, closed, rho) -> dict:
    if start.shape != rest.q.shape or not np.all(np.isfinite(start)):
        raise ConfigError(f"start: expected {rest.q.size} finite joint positions [rad], got {start.tolist()!r}")
    A0 = np.asarray(closed.A)
    scale = max(np.linalg.norm(A0 - np.eye(A0.shape[0])), 1e-300)
    variation, radius, same_side = 0.0, rho, True
    for s in np.linspace(0.0, 1.0, 6)[1:]:
        pose = _at_pose(controller, plant, rest, rest.q + s * (start - rest.q))
        cl, _, _ = assemble(controller, plant, options, pose.qpos, q_d)
        A = np.asarray(cl.A)
        variation = max(variation, float(np.linalg.norm(A - A0) / scale))
        r = spectral_radius(cl)
        radius = max(radius, r)
        same_side &= (r < 1.0) == (rho < 1.0)
    return dict(start=start.copy(), start_variation=variation, start_radius=radius,
                start_linear=bool(variation <= LINEAR_REGION and same_side))

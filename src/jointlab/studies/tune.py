"""LQR weights from a specification: settling time, overshoot and peak motor torque for a step.

The decentralized LQR (:mod:`jointlab.control.lqr`) runs u = K(x_d − x) on the motor-side
linear model of :func:`jointlab.control.design.linear_model`, whose joints are decoupled; with diagonal
Q and R its gain is block-diagonal, so each joint's two weights are tuned alone. Per joint:

1. Bryson's rule: Q_q = 1/x_max², Q_v = 1/v_max², R = 1/u_max², with x_max = K_r|Δq| (the
   motor-side step), v_max = 2·K_r|Δq|/t_s (twice the mean speed of a move done in t_s) and u_max
   the torque limit;
2. a bounded search over scale factors (α_q, α_v) on Q_q, Q_v (R fixed): a log-spaced grid, then
   Nelder–Mead (``scipy.optimize.minimize``) from the best grid point, clipped to the bounds.

Each candidate is judged on the *sampled* loop (ZOH at the control period, as the plant runs it)
of the nominal linear model, by the worst normalized ratio

    r = max(t_s/t_s,max, (OS + 0.001)/(OS_max + 0.001), |u|_peak/u_max)

(minimized: the result has equal margin on its tightest specs); the spec is met when r ≤ 1. The
torque spec is on u = τ_m − d, the linear model's input, i.e. the feedback part of the motor
torque; the plant verification (:func:`verify_on_plant`) runs the LQR *with* its disturbance term
d̂ (eq. 20, on the nominal model), which removes the gravity offset, and reports u = τ_m − d̂ against
the spec and the total τ_m beside it.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.optimize

from jointlab.control import design
from jointlab.errors import ConfigError
from jointlab.arm.params import ArmParams
from jointlab.sim.metrics import overshoot, settling_time

#: Slack added to overshoot ratios so that a zero-overshoot spec has a finite ratio [fraction].
OVERSHOOT_SLACK = 1e-3


@dataclass(frozen=True)
class TuneSpec:
    """A step and what its response must do, per joint.

    Attributes:
        q_start: start pose [rad]. step: step size Δq per joint [rad], nonzero.
        settling_time: t_s,max [s]: |q − q_goal| stays within band·|Δq| from then on.
        band: settling band as a fraction of |Δq| (e.g. 0.02).
        overshoot: OS_max, a fraction of |Δq| (>= 0).
        peak_motor_torque: u_max per joint [N·m], motor side, on u = τ_m − d.
    """

    q_start: tuple[float, ...]
    step: tuple[float, ...]
    settling_time: float
    band: float
    overshoot: float
    peak_motor_torque: tuple[float, ...]

    def __post_init__(self) -> None:
        # the tune file's [step] and [spec] sections of the schema, for files and Python callers alike
        from jointlab.schema.core import validate
        from jointlab.schema.kinds import Spec, Step

        size = validate(Step, {"size": self.step}, where="step").size  # its length is the joint count
        n = len(size)
        step = validate(Step, {"q_start": self.q_start, "size": size}, where="step", n=n)
        spec = validate(Spec, {"settling_time": self.settling_time, "band": self.band, "overshoot": self.overshoot,
                               "peak_motor_torque": self.peak_motor_torque}, where="spec", n=n)
        for name, value in (("q_start", step.q_start), ("step", step.size), ("settling_time", spec.settling_time),
                            ("band", spec.band), ("overshoot", spec.overshoot), ("peak_motor_torque", spec.peak_motor_torque)):
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        return len(self.step)


@dataclass(frozen=True)
class SearchOptions:
    """scale_min, scale_max: bounds of α_q, α_v; grid: points per axis; horizon: simulated time of
    each step response [s] (settling later than this counts as never); refine: Nelder–Mead after the grid."""

    scale_min: float = 1e-3
    scale_max: float = 1e4
    grid: int = 29
    horizon: float = 2.0
    refine: bool = True

    def __post_init__(self) -> None:
        from dataclasses import asdict

        from jointlab.schema.core import validate
        from jointlab.schema.kinds import Search

        checked = validate(Search, asdict(self), where="search")
        for name in ("scale_min", "scale_max", "grid", "horizon", "refine"):
            object.__setattr__(self, name, getattr(checked, name))


@dataclass(frozen=True, eq=False)
class StepMetrics:
    """Per joint: settling_time [s] (inf: not within the horizon), overshoot [fraction of |Δq|],
    peak_torque [N·m] (the feedback part u), final_error |q − q_goal| at the end [rad]."""

    settling_time: np.ndarray
    overshoot: np.ndarray
    peak_torque: np.ndarray
    final_error: np.ndarray

    def ratios(self, spec: TuneSpec) -> np.ndarray:
        """(n, 3): t_s/t_s,max, overshoot ratio, peak/u_max."""
        os_ratio = (self.overshoot + OVERSHOOT_SLACK) / (spec.overshoot + OVERSHOOT_SLACK)
        return np.column_stack([self.settling_time / spec.settling_time, os_ratio,
                                self.peak_torque / np.asarray(spec.peak_motor_torque)])

    def meets(self, spec: TuneSpec) -> np.ndarray:
        """(n, 3) booleans: settling, overshoot, torque met."""
        return np.column_stack([self.settling_time <= spec.settling_time, self.overshoot <= spec.overshoot + 1e-12,
                                self.peak_torque <= np.asarray(spec.peak_motor_torque) * (1 + 1e-12)])

    def to_dict(self) -> dict[str, list[float]]:
        return {k: [float(v) for v in getattr(self, k)] for k in ("settling_time", "overshoot", "peak_torque", "final_error")}


def response_metrics(t: np.ndarray, q: np.ndarray, q_goal: np.ndarray, step: np.ndarray, band: float, u: np.ndarray) -> StepMetrics:
    """Metrics of a step response: q (N, n) [rad] towards q_goal, motor torque u (N, n) [N·m].

    Settling and overshoot are :func:`jointlab.sim.metrics.settling_time` (band ``band·|Δq_i|``
    per joint, time since ``t[0]``) and :func:`jointlab.sim.metrics.overshoot` (along the step,
    as a fraction of ``|Δq_i|``); a joint that never settles has settling time ``inf`` here, so
    that ratios to the spec stay ordered (worse than any finite time) in the search.
    """
    step = np.asarray(step, float)
    err = np.asarray(q_goal, float) - q  # the error q_goal − q, as the metrics take it
    ts = np.empty(step.size)
    for i in range(step.size):
        ts[i] = settling_time(t, err[:, i], band * abs(step[i])) - t[0]
    ts[np.isnan(ts)] = math.inf
    return StepMetrics(settling_time=ts, overshoot=overshoot(err, step) / np.abs(step),
                       peak_torque=np.abs(u).max(axis=0), final_error=np.abs(err[-1]))


# ---------------------------------------------------------------------------------------------
# One joint
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Joint:
    A: np.ndarray
    B: np.ndarray
    evals: tuple[tuple[np.ndarray, np.ndarray], ...]
    kr: float
    step: float
    q_bryson: float
    v_bryson: float
    r: float


def _joint_models(lin: design.JointSpaceLinearModel, poses: list[design.JointSpaceLinearModel], spec: TuneSpec,
                  dt: float) -> list[_Joint]:
    """Per joint: the design model (the controller's, mean inertia) and the sampled diagonal
    models of each evaluation pose."""
    out = []
    n = lin.n
    for i in range(n):
        idx = [i, n + i]
        A = lin.A[np.ix_(idx, idx)]
        B = lin.B[np.ix_(idx, [i])]
        evals = []
        for pose in poses:
            m_ii = pose.M_m[i, i]
            f_ii = pose.F_m[i, i]
            Ap = np.array([[0.0, 1.0], [0.0, -f_ii / m_ii]])
            Bp = np.array([[0.0], [1.0 / m_ii]])
            M = np.zeros((3, 3))
            M[:2, :2], M[:2, 2:] = Ap * dt, Bp * dt
            E = scipy.linalg.expm(M)
            evals.append((E[:2, :2], E[:2, 2:]))
        kr = float(lin.gear_ratios[i])
        xq = kr * abs(spec.step[i])
        out.append(_Joint(A=A, B=B, evals=tuple(evals), kr=kr, step=spec.step[i], q_bryson=1 / xq**2,
                          v_bryson=1 / (2 * xq / spec.settling_time) ** 2, r=1 / spec.peak_motor_torque[i] ** 2))
    return out


def _gain(j: _Joint, aq: Any, av: Any) -> np.ndarray:
    """LQR gains (G, 2) of joint j's design model for scale factors aq, av (arrays of G), in
    closed form: for A = [[0, 1], [0, −a]], B = [0; b], Q = diag(q₁, q₂), R = r the Riccati
    solution gives k₁ = √(q₁/r), k₂ = (−a + √(a² + b²(2√(q₁r)/b + q₂)/r))/b."""
    aq, av = np.atleast_1d(np.asarray(aq, float)), np.atleast_1d(np.asarray(av, float))
    q1, q2, r = aq * j.q_bryson, av * j.v_bryson, j.r
    a, b = -j.A[1, 1], j.B[1, 0]
    s2 = np.sqrt(q1 * r) / b
    k1 = np.sqrt(q1 / r)
    k2 = (-a + np.sqrt(a**2 + b**2 * (2 * s2 + q2) / r)) / b
    return np.column_stack([k1, k2])


def _joint_response(Ad: np.ndarray, Bd: np.ndarray, j: _Joint, gains: np.ndarray, horizon: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Motor-side error e_k = x_d − x_k (G, N, 2) of the sampled loops for gains (G, 2), and u (G, N)."""
    steps = int(round(horizon / dt)) + 1
    G = gains.shape[0]
    phi = Ad[None] - Bd[None] @ gains[:, None, :]  # (G, 2, 2)
    e = np.empty((G, steps, 2))
    e[:, 0] = [j.kr * j.step, 0.0]
    for k in range(1, steps):
        e[:, k] = np.einsum("gij,gj->gi", phi, e[:, k - 1])
    u = np.einsum("gj,gkj->gk", gains, e)
    return e, u


def _joint_scores(j: _Joint, spec: TuneSpec, i: int, gains: np.ndarray, horizon: float, dt: float) -> np.ndarray:
    """Worst normalized ratio of each gain over the evaluation poses (decoupled)."""
    return np.max([_pose_scores(Ad, Bd, j, spec, i, gains, horizon, dt) for Ad, Bd in j.evals], axis=0)


def _pose_scores(Ad, Bd, j: _Joint, spec: TuneSpec, i: int, gains: np.ndarray, horizon: float, dt: float) -> np.ndarray:
    e, u = _joint_response(Ad, Bd, j, gains, horizon, dt)
    t = np.arange(e.shape[1]) * dt
    out = np.empty(gains.shape[0])
    for g in range(gains.shape[0]):
        q_err = -e[g, :, 0:1] / j.kr  # q − q_goal [rad]
        m = response_metrics(t, q_err, np.zeros(1), np.array([j.step]), spec.band, u[g][:, None])
        ts = m.settling_time[0] if math.isfinite(m.settling_time[0]) else 10 * horizon
        if not np.all(np.isfinite(e[g])) or np.abs(e[g]).max() > 1e6 * abs(j.kr * j.step):
            ts = 100 * horizon  # unstable when sampled
        ratios = [ts / spec.settling_time, (m.overshoot[0] + OVERSHOOT_SLACK) / (spec.overshoot + OVERSHOOT_SLACK),
                  m.peak_torque[0] / spec.peak_motor_torque[i]]
        out[g] = max(ratios)
    return out


# ---------------------------------------------------------------------------------------------
# Tuning
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class TuneResult:
    """The chosen weights and what they achieve on the nominal linear model.

    Attributes:
        Q: (2n,) diagonal of the state weight on (q_m, q̇_m). R: (n,) diagonal of the input weight.
        scales: (n, 2) α_q, α_v per joint. bryson_Q: (2n,) Bryson's Q before scaling.
        design: the :class:`~jointlab.control.design.LqrDesign` of the full model with these weights.
        linear: :class:`StepMetrics` on the sampled linear loop. ratio: worst normalized ratio per joint.
        feasible: every spec met on the linear model (ratio ≤ 1 with each spec checked).
        warnings: design warnings (sampling).
    """

    Q: np.ndarray
    R: np.ndarray
    scales: np.ndarray
    bryson_Q: np.ndarray
    design: design.LqrDesign
    linear: StepMetrics
    ratio: np.ndarray
    feasible: bool
    warnings: list[str] = field(default_factory=list)


def linear_step(lin: design.JointSpaceLinearModel, K: np.ndarray, spec: TuneSpec, dt: float, horizon: float) -> StepMetrics:
    """The step of ``spec`` on the ZOH-sampled loop of the full linear model with gain ``K``."""
    n = lin.n
    ad, bd = lin.discretize(dt)
    steps = int(round(horizon / dt)) + 1
    kr = lin.gear_ratios
    # e = x_d − x obeys e_{k+1} = (A_d − B_d K) e_k exactly (x_d is a rest state, A_d x_d = x_d);
    # powers of Φ in blocks of m: e_{am+b} = Φ^b (Φ^m)^a e_0.
    phi = ad - bd @ np.asarray(K, float)
    m = 64
    powers = np.empty((m, 2 * n, 2 * n))
    powers[0] = np.eye(2 * n)
    for b in range(1, m):
        powers[b] = phi @ powers[b - 1]
    big = phi @ powers[m - 1]
    blocks = -(-steps // m)
    starts = np.empty((blocks, 2 * n))
    starts[0] = np.concatenate([kr * np.asarray(spec.step, float), np.zeros(n)])
    for a in range(1, blocks):
        starts[a] = big @ starts[a - 1]
    e = np.einsum("bij,aj->abi", powers, starts).reshape(-1, 2 * n)[:steps]
    u = e @ np.asarray(K, float).T
    q = np.asarray(spec.q_start) + np.asarray(spec.step) - e[:, :n] / kr
    t = np.arange(steps) * dt
    return response_metrics(t, q, np.asarray(spec.q_start) + spec.step, np.asarray(spec.step), spec.band, u)


def pose_model(arm: ArmParams, q: Any) -> design.JointSpaceLinearModel:
    """The motor-side linear model at pose ``q`` [rad] with gravity removed (as d̂ does) and the
    coupling kept: M_m = J_m + K_r⁻¹ M_link(q) K_r⁻¹ (full), the exact first-order dynamics of the
    plant about rest at q under u = τ_m − d̂."""
    from jointlab.model.pinocchio_model import ControllerModel

    model = ControllerModel.from_params(arm)
    kr = np.asarray(arm.gear_ratios)
    m_link = model.mass_matrix(np.asarray(q, float)) - np.diag(arm.armature)
    m_m = np.diag(arm.rotor_inertias) + m_link / np.outer(kr, kr)
    f_m = np.diag(np.asarray(arm.viscous_friction) / kr**2)
    n = arm.n
    z = np.zeros((n, n))
    minv = np.linalg.inv(m_m)
    A = np.block([[z, np.eye(n)], [z, -minv @ f_m]])
    B = np.vstack([z, minv])
    return design.JointSpaceLinearModel(A=A, B=B, M_m=m_m, F_m=f_m, gear_ratios=kr)


def _weights(joints: list[_Joint], log_scales: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = len(joints)
    sc = 10 ** np.asarray(log_scales).reshape(n, 2)
    Q = np.concatenate([[j.q_bryson for j in joints], [j.v_bryson for j in joints]]) * np.concatenate([sc[:, 0], sc[:, 1]])
    return Q, np.array([j.r for j in joints])


def evaluate(lin: design.JointSpaceLinearModel, poses: list[design.JointSpaceLinearModel], K: np.ndarray, spec: TuneSpec,
             dt: float, horizon: float) -> tuple[StepMetrics, np.ndarray]:
    """The step on each pose model with gain K; (the worst metrics over poses, worst ratio per joint)."""
    runs = [linear_step(p, K, spec, dt, horizon) for p in poses]
    worst = StepMetrics(*(np.max([getattr(r, f) for r in runs], axis=0)
                          for f in ("settling_time", "overshoot", "peak_torque", "final_error")))
    return worst, worst.ratios(spec).max(axis=1)


def tune_lqr(arm: ArmParams, spec: TuneSpec, options: SearchOptions = SearchOptions(), *, dt: float = design.DEFAULT_DT) -> TuneResult:
    """Q and R of the decentralized LQR meeting ``spec``, or, when no weights in the search box
    do, the closest (smallest worst ratio) found.

    The gain is the one the ``lqr`` controller computes (:func:`design.lqr_gains` on the nominal
    mean-inertia model); each candidate is judged on the nominal linear model at the step's start
    and goal poses (:func:`pose_model`: M(q) there, joint coupling included), sampled at ``dt``,
    taking the worse of the two. The grid search works joint by joint on those models' diagonals;
    Nelder–Mead then refines all 2n scales together on the coupled models."""
    if spec.n != arm.n:
        raise ConfigError(f"step.size: expected {arm.n} joints (the arm's), got {spec.n}")
    lin = design.linear_model(arm)
    goal = np.asarray(spec.q_start) + np.asarray(spec.step)
    poses = [pose_model(arm, spec.q_start), pose_model(arm, goal)]
    joints = _joint_models(lin, poses, spec, dt)
    lo, hi = math.log10(options.scale_min), math.log10(options.scale_max)
    axis = np.linspace(lo, hi, options.grid)
    x0 = np.zeros((arm.n, 2))
    for i, j in enumerate(joints):
        aq, av = (g.ravel() for g in np.meshgrid(axis, axis, indexing="ij"))
        gains = _gain(j, 10**aq, 10**av)
        best = int(np.argmin(_joint_scores(j, spec, i, gains, options.horizon, dt)))
        x0[i] = aq[best], av[best]

    def design_of(x: np.ndarray):
        Q, R = _weights(joints, np.clip(x, lo, hi))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            d = design.lqr_gains(lin, Q, R, dt=dt)
        return Q, R, d, caught

    def objective(x: np.ndarray) -> float:
        _, _, d, _ = design_of(x)
        return float(evaluate(lin, poses, np.asarray(d.K), spec, dt, options.horizon)[1].max())

    x = x0.ravel()
    if options.refine:
        res = scipy.optimize.minimize(objective, x, method="Nelder-Mead", options={"xatol": 1e-3, "fatol": 1e-4, "maxfev": 60 * arm.n})
        if objective(res.x) <= objective(x):
            x = np.clip(res.x, lo, hi)
    Q, R, lqr, caught = design_of(x)
    metrics, ratio = evaluate(lin, poses, np.asarray(lqr.K), spec, dt, options.horizon)
    return TuneResult(Q=Q, R=R, scales=10 ** x.reshape(arm.n, 2), bryson_Q=_weights(joints, np.zeros(2 * arm.n))[0],
                      design=lqr, linear=metrics, ratio=ratio, feasible=bool(metrics.meets(spec).all()),
                      warnings=[f"{w.category.__name__}: {w.message}" for w in caught])


@dataclass(frozen=True, eq=False)
class PlantCheck:
    """The step on the MuJoCo plant: metrics with u = τ_m − d̂ (or τ_m without d̂), the peak total
    motor torque per joint [N·m], and whether each spec is met."""

    metrics: StepMetrics
    peak_total_torque: np.ndarray
    meets: np.ndarray
    disturbance_rejection: bool
    complete: bool


def lqr_gains_table(result: TuneResult, *, disturbance_rejection: bool) -> dict[str, Any]:
    """The ``[[controllers]]`` gains of an experiment file for these weights."""
    return {"Q": [float(v) for v in result.Q], "R": [float(v) for v in result.R],
            "disturbance_rejection": bool(disturbance_rejection)}


def verify_on_plant(arm: ArmParams, result: TuneResult, spec: TuneSpec, *, duration: float,
                    disturbance_rejection: bool = True) -> PlantCheck:
    """Run the tuned LQR (nominal model) on the MuJoCo plant of ``arm`` for the step of ``spec``."""
    from jointlab.control import make_controller
    from jointlab.model.pinocchio_model import ControllerModel
    from jointlab.plant.mujoco_plant import Plant
    from jointlab.sim.references import Constant
    from jointlab.sim import simulate

    plant = Plant.from_params(arm)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", design.SamplingWarning)
        ctrl = make_controller("lqr", lqr_gains_table(result, disturbance_rejection=disturbance_rejection),
                               ControllerModel.from_params(arm), dt=plant.control_period)
    goal = np.asarray(spec.q_start) + np.asarray(spec.step)
    traj = simulate(plant, ctrl, Constant(tuple(goal)), duration=duration, q0=np.asarray(spec.q_start), dq0=np.zeros(arm.n))[0]
    feedback = traj.u - traj.extras["d"] if disturbance_rejection else traj.u
    m = response_metrics(traj.t, traj.q, goal, np.asarray(spec.step), spec.band, feedback)
    if not traj.complete:
        m = StepMetrics(np.full(arm.n, math.inf), m.overshoot, m.peak_torque, m.final_error)
    return PlantCheck(metrics=m, peak_total_torque=np.abs(traj.u).max(axis=0), meets=m.meets(spec),
                      disturbance_rejection=disturbance_rejection, complete=traj.complete)

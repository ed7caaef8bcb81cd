"""Peers for the benchmark: the same 2 s tasks on roboticstoolbox-python and on Drake, side by side.

A user's alternatives to jointlab are a hand-rolled loop around Robotics Toolbox for Python (its
``fdyn`` integrates the forward dynamics with SciPy's RK45 and calls a torque function) or a Drake
diagram (a continuous ``MultibodyPlant`` under an error-controlled integrator). Every side runs the
report's 2R arm (10 kg, 1 m links, COM at mid-link, slender rods, K_r = 4, J_m = 0.01 kg·m²,
F_v = 1 N·m·s/rad), in one process, timed alternately (the median of a few repeats of each):

* ``pd_g``: regulation from q = (0, 0) to :data:`GOAL` for :data:`DURATION` s under the joint-side
  law tau = K_p e + K_d ė + g(q), K_p = :data:`KP` N·m/rad, K_d = :data:`KD` N·m·s/rad. On MuJoCo
  this is jointlab's ``pd_g`` (its gains are joint-side; it sends tau_m = K_r⁻¹ tau); on Drake a
  ``PidController`` (ki = 0) plus ``InverseDynamics`` in gravity-compensation mode; on rtb a torque
  function with ``gravload``.
* ``fbl``: tracking of the report's eq. 27 reference for :data:`DURATION` s from q = (0, 0) under
  computed torque, tau = M(q)(q̈_d + K_d ė + K_p e) + C(q, q̇)q̇ + g(q) + F_v q̇ with jointlab's default
  gains (:data:`FBL_KP` 1/s², :data:`FBL_KD` 1/s). On MuJoCo this is jointlab's ``fbl`` on its
  exact controller model (Pinocchio, armature K_r²·J_m, friction F_v); on Drake its own
  ``InverseDynamicsController`` (kp, kd, ki = 0, reference acceleration) on a second
  ``MultibodyPlant`` parsed from the same URDF. Drake's inverse dynamics is
  M(q)v̇_d + C(q, v)v − τ_g(q) − τ_app with the reflected inertia in M and the joint damping in
  τ_app, so with rotor inertia and damping in its model it is the same law as jointlab's, term for
  term; its v̇_d = q̈_d + kp(q_d − q) + kd(q̇_d − q̇) is jointlab's y.

The Drake plant (:func:`drake_plant`) is parsed from the URDF jointlab writes for the arm
(:func:`jointlab.arm.urdf.arm_urdf`), welded at ``base``, continuous (``time_step = 0``):

* friction: the URDF's ``<dynamics damping>`` = F_v, which Drake's parser makes the joint's
  viscous damping, as MuJoCo's joint ``damping``;
* drive: each ``<transmission>`` becomes a ``JointActuator``; jointlab's ``rotorInertia`` and
  ``mechanicalReduction`` beside it (read by :func:`jointlab.arm.urdf.drives_from_urdf`) are set as
  the actuator's rotor inertia and gear ratio, so Drake adds the reflected inertia K_r²·J_m to the
  diagonal of M(q), as MuJoCo's joint ``armature`` does. Drake's actuation input is the joint torque
  (the gear ratio enters only the reflected inertia, and its parser says it does not scale the
  actuation by ``mechanicalReduction``: that warning is silenced while parsing). MuJoCo's ``ctrl``
  is the motor torque tau_m and its joint torque K_r·tau_m: both sides receive the same joint
  torque tau.
* gravity: ``ArmParams.gravity`` along −z, as the MJCF has it.

The controllers of jointlab run every 1 ms and hold their torque over the period. So does the
Drake side: the law's output goes through a ``ZeroOrderHold`` of 1 ms (sampled at t_k = k ms,
t_0 = 0 included) into the plant, and the simulator integrates between the samples with an
error-controlled integrator at target accuracy :data:`DRAKE_ACCURACY`: Runge-Kutta 3 (Drake's
default) and Runge-Kutta 5, each timed; the peer's time is the faster one's (RK3 on pd_g, RK5 on
fbl, where RK3 at this accuracy takes ~15 steps per control period). The only difference between
the MuJoCo and Drake trajectories is then the integration (MuJoCo: RK4 in 2 substeps per period,
converged to ~1e-6 rad on the shipped experiments): the largest |Δq| over the run, sampled at the
control rows, must stay within :data:`AGREEMENT_BOUND` for every Drake integrator, which makes
Drake a second, independent witness of the physics besides a speed peer (measured: ~3e-10 rad). rtb runs its torque function continuously (at every RK45 stage, SciPy's default
tolerances), so its |Δq| is reported for information only; its arm carries the same rotor inertia
(``Jm``, ``G``) and friction (``B`` = F_v/K_r², which rtb scales by G²) as the plant.

Optional: needs ``pip install 'jointlab[peer]'`` (roboticstoolbox-python, drake).
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import importlib.util
import logging
import math
import statistics
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointlab.arm.params import ArmParams
from jointlab.arm.urdf import arm_urdf, drives_from_urdf
from jointlab.bench.targets import Target, target
from jointlab.control import make_controller
from jointlab.control.fbl import FblGains
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.plant.mujoco_plant import Plant
from jointlab.sim import simulate
from jointlab.sim.references import Constant, Reference, report_eq27

#: pd_g's joint-side gains [N·m/rad], [N·m·s/rad], its goal [rad] and every task's length [s].
KP, KD = 500.0, 100.0
GOAL = np.array([np.pi / 2, -np.pi / 2])
DURATION = 2.0
#: fbl's outer-loop gains [1/s²], [1/s]: jointlab's defaults.
FBL_KP, FBL_KD = FblGains().kp, FblGains().kd
#: The control period of every side that samples its law [s].
CONTROL_PERIOD = 1e-3
#: Drake's error-controlled integrators the peer is timed with (its default, RK3, and RK5, the
#: faster on fbl: at this accuracy RK3 needs ~15 steps per control period there, RK5 about one),
#: and their target accuracy. The peer's time is the faster one's.
DRAKE_INTEGRATORS = ("runge_kutta3", "runge_kutta5")
DRAKE_INTEGRATOR = DRAKE_INTEGRATORS[0]
DRAKE_ACCURACY = 1e-8
#: The largest |Δq| [rad] MuJoCo's and Drake's trajectories may differ by over a run for the Drake
#: rows to count (MuJoCo's default integration is converged to ~1e-6 rad; Drake's to far better).
AGREEMENT_BOUND = 1e-5
#: Dynamics evaluations of jointlab's default integration over a task: RK4 (4 stages) × 2 substeps
#: × 2000 control periods.
JOINTLAB_EVALUATIONS = 4 * 2 * int(round(DURATION / CONTROL_PERIOD))
#: Tasks by name.
TASKS = ("pd_g", "fbl")

NOT_INSTALLED = "not installed (pip install 'jointlab[peer]')"


def installed(module: str) -> bool:
    """Whether ``module`` (``"pydrake"``, ``"roboticstoolbox"``) can be imported."""
    return importlib.util.find_spec(module) is not None


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


# ---------------------------------------------------------------------------------------------
# jointlab (MuJoCo plant, Pinocchio controller model)
# ---------------------------------------------------------------------------------------------
def task_reference(task: str) -> Reference:
    """The reference of ``task``: the constant :data:`GOAL` (pd_g) or the report's eq. 27 (fbl)."""
    if task == "pd_g":
        return Constant(tuple(GOAL))
    if task == "fbl":
        return report_eq27()
    raise ValueError(f"task: expected one of {TASKS}, got {task!r}")


def jointlab_runner(task: str, params: ArmParams | None = None) -> Callable[[], Any]:
    """A function running ``task`` once on jointlab (plant and controller built beforehand) and
    returning its :class:`~jointlab.sim.loop.Trajectory`."""
    params = params or ArmParams()
    plant, model = Plant.from_params(params), ControllerModel.from_params(params)
    gains = {"kp": KP, "kd": KD} if task == "pd_g" else {"kp": FBL_KP, "kd": FBL_KD}
    ctrl = make_controller(task, gains, model, dt=CONTROL_PERIOD)
    ref = task_reference(task)
    return lambda: simulate(plant, ctrl, ref, duration=DURATION, q0=np.zeros(params.n))[0]


# ---------------------------------------------------------------------------------------------
# Drake
# ---------------------------------------------------------------------------------------------
@contextlib.contextmanager
def _quiet_drake_parser() -> Iterator[None]:
    """Within the block, Drake's parser warnings are not printed (its note that it does not scale
    actuation by ``mechanicalReduction``: jointlab's URDF carries the reduction for the reflected
    inertia, and the actuation on both engines is the joint torque)."""
    logger = logging.getLogger("drake")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def drake_plant(urdf: str, *, gravity: float, rotor_inertia: bool = True, damping: bool = True) -> Any:
    """A finalized continuous ``MultibodyPlant`` of the arm in ``urdf`` (text jointlab wrote).

    The ``base`` link is welded to the world; each actuator gets the rotor inertia J_m and gear
    ratio K_r of its joint's ``<transmission>`` (reflected inertia K_r²·J_m), the joints keep the
    URDF's damping F_v; gravity [m/s²] acts along −z. ``rotor_inertia=False`` or ``damping=False``
    leave those out (a deliberately different physics, for tests).
    """
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant
    from pydrake.multibody.tree import JointActuatorIndex

    plant = MultibodyPlant(time_step=0.0)
    with _quiet_drake_parser():
        Parser(plant).AddModelsFromString(urdf, "urdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base"))
    drives = drives_from_urdf(urdf)
    names = [j.get("name") for j in ET.fromstring(urdf).findall("joint")
             if j.get("type") in ("revolute", "continuous", "prismatic")]
    for a in range(plant.num_actuators()):
        actuator = plant.get_joint_actuator(JointActuatorIndex(a))
        i = names.index(actuator.joint().name())
        actuator.set_default_gear_ratio(drives.gear_ratios[i])
        actuator.set_default_rotor_inertia(drives.rotor_inertias[i] if rotor_inertia else 0.0)
        if not damping:
            actuator.joint().set_default_damping(0.0)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -gravity])
    plant.Finalize()
    return plant


@dataclass
class DrakeRun:
    """One Drake simulation: the state at every control row, and the integrator's work."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    steps: int
    derivative_evaluations: int


class DrakeTask:
    """The diagram of ``task`` on Drake, built once; :meth:`run` simulates it from q = 0.

    Plant and controller model are two ``MultibodyPlant`` parsed from the same URDF. The law's
    torque reaches the plant through a 1 ms ``ZeroOrderHold``; a ``VectorLogSink`` records the
    plant's state every 1 ms. ``rotor_inertia=False`` or ``damping=False`` change the simulated
    plant only (the controller's model stays exact, as jointlab's): a deliberately different physics
    under the same law, which must not agree with MuJoCo.
    """

    def __init__(self, task: str, params: ArmParams | None = None, *, rotor_inertia: bool = True,
                 damping: bool = True, accuracy: float = DRAKE_ACCURACY, integrator: str = DRAKE_INTEGRATOR):
        from pydrake.systems.controllers import InverseDynamics, InverseDynamicsController, PidController
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.primitives import (
            Adder, ConstantVectorSource, Demultiplexer, LogVectorOutput, TrajectorySource, ZeroOrderHold)
        from pydrake.trajectories import PiecewisePolynomial

        self.params = params = params or ArmParams()
        self.accuracy, self.integrator = accuracy, integrator
        n = params.n
        urdf = arm_urdf(params)
        builder = DiagramBuilder()
        self.plant = plant = builder.AddSystem(
            drake_plant(urdf, gravity=params.gravity, rotor_inertia=rotor_inertia, damping=damping))
        self._model = model = drake_plant(urdf, gravity=params.gravity)  # the controller's own model, exact
        hold = builder.AddSystem(ZeroOrderHold(CONTROL_PERIOD, n))
        state = plant.get_state_output_port()
        if task == "pd_g":
            pid = builder.AddSystem(PidController(np.full(n, KP), np.zeros(n), np.full(n, KD)))
            goal = builder.AddSystem(ConstantVectorSource(np.concatenate([GOAL, np.zeros(n)])))
            gravity = builder.AddSystem(InverseDynamics(model, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
            total = builder.AddSystem(Adder(2, n))
            builder.Connect(state, pid.get_input_port_estimated_state())
            builder.Connect(goal.get_output_port(), pid.get_input_port_desired_state())
            builder.Connect(state, gravity.get_input_port_estimated_state())
            builder.Connect(pid.get_output_port_control(), total.get_input_port(0))
            builder.Connect(gravity.get_output_port_generalized_force(), total.get_input_port(1))
            law = total.get_output_port()
        elif task == "fbl":
            idc = builder.AddSystem(InverseDynamicsController(
                model, np.full(n, FBL_KP), np.zeros(n), np.full(n, FBL_KD), has_reference_acceleration=True))
            # the reference as jointlab samples it; exact at the control rows, where the hold reads it
            t = np.arange(int(round(DURATION / CONTROL_PERIOD)) + 1) * CONTROL_PERIOD
            ref = task_reference(task).sample(t)
            rows = np.hstack([ref.q, ref.dq, ref.ddq]).T
            source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(t, rows)))
            split = builder.AddSystem(Demultiplexer([2 * n, n]))
            builder.Connect(source.get_output_port(), split.get_input_port())
            builder.Connect(state, idc.get_input_port_estimated_state())
            builder.Connect(split.get_output_port(0), idc.get_input_port_desired_state())
            builder.Connect(split.get_output_port(1), idc.get_input_port_desired_acceleration())
            law = idc.get_output_port_control()
        else:
            raise ValueError(f"task: expected one of {TASKS}, got {task!r}")
        builder.Connect(law, hold.get_input_port())
        builder.Connect(hold.get_output_port(), plant.get_actuation_input_port())
        self.logger = LogVectorOutput(state, builder, publish_period=CONTROL_PERIOD)
        self.diagram = builder.Build()

    def run(self) -> DrakeRun:
        """Simulate :data:`DURATION` s from rest at q = 0 (a fresh simulator each call)."""
        from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

        n = self.params.n
        simulator = Simulator(self.diagram)
        context = simulator.get_mutable_context()
        plant_context = self.plant.GetMyMutableContextFromRoot(context)
        self.plant.SetPositionsAndVelocities(plant_context, np.zeros(2 * n))
        ResetIntegratorFromFlags(simulator, self.integrator, CONTROL_PERIOD)
        integrator = simulator.get_mutable_integrator()
        integrator.set_target_accuracy(self.accuracy)
        simulator.Initialize()
        simulator.AdvanceTo(DURATION)
        log = self.logger.FindLog(context)
        t, x = log.sample_times(), log.data().T
        # one sample per control row (a publish at t = 0 may appear twice: Initialize and the first step)
        keep = np.concatenate([[True], np.diff(t) > 0.5 * CONTROL_PERIOD])
        return DrakeRun(t=t[keep], q=x[keep, :n], dq=x[keep, n:], steps=integrator.get_num_steps_taken(),
                        derivative_evaluations=integrator.get_num_derivative_evaluations())


def max_abs_dq(t_a: np.ndarray, q_a: np.ndarray, t_b: np.ndarray, q_b: np.ndarray) -> float:
    """The largest |Δq| [rad] over the rows both trajectories have at the same times (to 1 µs)."""
    ia = np.rint(np.asarray(t_a) / CONTROL_PERIOD).astype(int)
    ib = np.rint(np.asarray(t_b) / CONTROL_PERIOD).astype(int)
    common, ja, jb = np.intersect1d(ia, ib, return_indices=True)
    if common.size == 0:
        return math.nan
    return float(np.max(np.abs(np.asarray(q_a)[ja] - np.asarray(q_b)[jb])))


# ---------------------------------------------------------------------------------------------
# roboticstoolbox-python
# ---------------------------------------------------------------------------------------------
def _rtb_arm(params: ArmParams):
    """The arm as an rtb ``DHRobot``: DH's x-y plane is the arm's vertical plane, +y up.

    rtb's ``gravity`` is the gravitational acceleration, so [0, −g, 0] pulls towards −y; the motor
    inertia ``Jm`` = J_m with ``G`` = K_r gives the reflected K_r²·J_m, and ``B`` is motor-referred
    (rtb's joint friction is G²·B q̇), so B = F_v/K_r². Its ``accel`` then equals MuJoCo's q̈.
    """
    import roboticstoolbox as rtb

    links = [
        rtb.RevoluteDH(a=params.lengths[i], m=params.masses[i], r=[params.com_offsets[i] - params.lengths[i], 0, 0],
                       I=[params.axial_inertias[i], params.inertias[i], params.inertias[i], 0, 0, 0],
                       B=params.viscous_friction[i] / params.gear_ratios[i] ** 2,
                       Jm=params.rotor_inertias[i], G=params.gear_ratios[i])
        for i in range(params.n)
    ]
    robot = rtb.DHRobot(links, name="report 2R")
    robot.gravity = [0.0, -params.gravity, 0.0]
    return robot


@dataclass
class RtbRun:
    """One rtb ``fdyn`` run: q, q̇ every 1 ms from t = 0 (rtb's interpolation; t = 2 s is not in
    it), and how many times RK45 called the torque function (once per dynamics evaluation)."""

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    evaluations: int


def rtb_runner(params: ArmParams | None = None, *, solver_args: dict | None = None) -> Callable[[], RtbRun]:
    """A function running the pd_g task once on rtb's ``fdyn`` (SciPy RK45, its default tolerances
    unless ``solver_args`` says otherwise)."""
    params = params or ArmParams()
    robot = _rtb_arm(params)
    calls = [0]

    def torque(robot, t, q, qd):
        calls[0] += 1
        return KP * (GOAL - q) - KD * qd + robot.gravload(q)

    def run() -> RtbRun:
        calls[0] = 0
        out = robot.fdyn(DURATION, np.zeros(params.n), torque, qd0=np.zeros(params.n), dt=CONTROL_PERIOD,
                         solver_args=solver_args)
        return RtbRun(t=np.asarray(out.t), q=np.asarray(out.q), dq=np.asarray(out.qd), evaluations=calls[0])

    return run


def rtb_pd_gravity_time(*, repeats: int = 3) -> dict:
    """Wall time of the pd_g task on rtb and jointlab, and where each arm ends [s, rad]."""
    rtb_run, ours_run = rtb_runner(), jointlab_runner("pd_g")
    rtb_run()
    ours_run()  # warm-up (first call compiles the law)
    rtb_times, ours = [], []
    out = traj = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = rtb_run()
        rtb_times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        traj = ours_run()
        ours.append(time.perf_counter() - t0)
    a, b = statistics.median(rtb_times), statistics.median(ours)
    return {
        "task": "2 s PD + gravity compensation on the report's 2R",
        "roboticstoolbox_fdyn_s": a,
        "jointlab_s": b,
        "ratio": a / b,
        "final_q_roboticstoolbox": np.asarray(out.q[-1]).tolist(),
        "final_q_jointlab": traj.q[-1].tolist(),
        "max_abs_dq_rad": max_abs_dq(out.t, out.q, traj.t, traj.q),
        "roboticstoolbox_evaluations": out.evaluations,
        "note": "rtb: SciPy RK45 at its default tolerances, the law continuous; jointlab: MuJoCo RK4 × 2 at "
                "1 ms, the law held over each period; both with rotor inertia and friction",
    }


# ---------------------------------------------------------------------------------------------
# Timing side by side, and the target rows
# ---------------------------------------------------------------------------------------------
def time_alternately(runs: dict[str, Callable[[], Any]], repeats: int) -> tuple[dict[str, float], dict[str, Any]]:
    """Median wall time [s] of each run over ``repeats``, the runs taking turns (after one untimed
    warm-up each, whose result is returned as the trajectory of that side)."""
    results = {name: run() for name, run in runs.items()}
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeats):
        for name, run in runs.items():
            t0 = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - t0)
    return {name: statistics.median(v) for name, v in times.items()}, results


def compare_task(task: str, *, repeats: int, with_rtb: bool = False, with_drake: bool = True) -> dict[str, Any]:
    """Run ``task`` on jointlab and the installed peers, taking turns; times [s] and |Δq| [rad].

    Drake runs once per integrator of :data:`DRAKE_INTEGRATORS`; ``drake_s`` is the fastest of
    them (``drake_integrator``), ``drake_max_abs_dq_rad`` the largest |Δq| of any of them, and
    ``drake_runs`` has each one's time, ratio, |Δq| and integrator work.
    """
    runs: dict[str, Callable[[], Any]] = {"jointlab": jointlab_runner(task)}
    if with_drake:
        for integrator in DRAKE_INTEGRATORS:
            runs[f"drake:{integrator}"] = DrakeTask(task, integrator=integrator).run
    if with_rtb:
        runs["rtb"] = rtb_runner()
    times, results = time_alternately(runs, repeats)
    ours = results["jointlab"]
    base = times["jointlab"]
    out: dict[str, Any] = {"task": task, "repeats": repeats, "jointlab_s": base,
                           "jointlab_complete": bool(ours.complete), "jointlab_final_q": ours.q[-1].tolist()}
    if with_rtb:
        r = results["rtb"]
        out.update(rtb_s=times["rtb"], rtb_ratio=times["rtb"] / base, rtb_max_abs_dq_rad=max_abs_dq(r.t, r.q, ours.t, ours.q),
                   rtb_final_q=r.q[-1].tolist(), rtb_evaluations=r.evaluations)
    if with_drake:
        each = {}
        for integrator in DRAKE_INTEGRATORS:
            name = f"drake:{integrator}"
            r = results[name]
            each[integrator] = {"s": times[name], "ratio": times[name] / base,
                                "max_abs_dq_rad": max_abs_dq(r.t, r.q, ours.t, ours.q), "steps": r.steps,
                                "derivative_evaluations": r.derivative_evaluations, "final_q": r.q[-1].tolist()}
        fastest = min(each, key=lambda k: each[k]["s"])
        dqs = [e["max_abs_dq_rad"] for e in each.values()]
        out.update(drake_s=each[fastest]["s"], drake_ratio=each[fastest]["ratio"], drake_integrator=fastest,
                   drake_max_abs_dq_rad=math.nan if any(not math.isfinite(d) for d in dqs) else max(dqs),
                   drake_steps=each[fastest]["steps"],
                   drake_derivative_evaluations=each[fastest]["derivative_evaluations"], drake_runs=each)
    return out


_GOALS = {
    "peer.rtb.pd_g": "jointlab pd_g 2 s ≤ 1.0× roboticstoolbox-python fdyn (same task, same arm)",
    "peer.drake.pd_g": f"jointlab pd_g 2 s ≤ 1.0× Drake MultibodyPlant (error control at {DRAKE_ACCURACY:g}), "
                       f"trajectories within {AGREEMENT_BOUND:g} rad",
    "peer.drake.fbl": f"jointlab fbl 2 s ≤ 1.0× Drake InverseDynamicsController on MultibodyPlant "
                      f"(error control at {DRAKE_ACCURACY:g}), trajectories within {AGREEMENT_BOUND:g} rad",
}


def _row(id: str, task: dict[str, Any] | None, peer: str, *, judged: bool) -> Target:
    """The target row of ``peer`` on a compared ``task`` (None: the peer is not installed).

    value = peer time / jointlab time, met when >= 1.0; for Drake the peer's time is its fastest
    integrator's. For a ``judged`` row (Drake) the engines must also agree: when |Δq| (the largest
    over Drake's integrators) exceeds :data:`AGREEMENT_BOUND` or is not finite, the time comparison
    is void -- the peer integrated a different system -- and value is NaN (missed), the ratio kept
    in ``measured`` as ``time_ratio``. So ``met`` means faster *and* agreeing.
    """
    if task is None:
        return target(id, _GOALS[id], math.nan, 1.0, sense=">=", profile=NOT_INSTALLED, note=NOT_INSTALLED)
    ratio, dq = task[f"{peer}_ratio"], task[f"{peer}_max_abs_dq_rad"]
    measured = {f"{peer}_s": task[f"{peer}_s"], "time_ratio": ratio, "max_abs_dq_rad": dq,
                "dq_bound_rad": AGREEMENT_BOUND, "dq_in_verdict": judged, "repeats": task["repeats"]}
    if peer == "drake":
        measured.update(integrator=task.get("drake_integrator"), accuracy=DRAKE_ACCURACY, steps=task["drake_steps"],
                        derivative_evaluations=task["drake_derivative_evaluations"])
        for integrator, e in task.get("drake_runs", {}).items():
            measured[f"{integrator}_s"] = e["s"]
            measured[f"{integrator}_max_abs_dq_rad"] = e["max_abs_dq_rad"]
    else:
        measured.update(integrator="SciPy RK45, default tolerances", evaluations=task["rtb_evaluations"])
    baseline = {"jointlab_s": task["jointlab_s"], "integrator": "MuJoCo RK4 × 2 substeps per 1 ms"}
    agree = math.isfinite(dq) and dq <= AGREEMENT_BOUND
    value = ratio if (agree or not judged) else math.nan
    if judged and not agree:
        profile = (f"MuJoCo and Drake disagree: largest |Δq| = {dq:.3g} rad > {AGREEMENT_BOUND:g} rad over the "
                   f"run, so the time ratio ({ratio:.3g}) compares different physics")
    elif peer == "rtb":
        profile = (f"rtb takes {task['rtb_s'] * 1e3:.1f} ms against jointlab's {task['jointlab_s'] * 1e3:.1f} ms "
                   f"(median of {task['repeats']}): its RK45 at rtol 1e-3 evaluates the dynamics "
                   f"{task['rtb_evaluations']} times over the smooth regulation, jointlab's RK4 × 2 "
                   f"{JOINTLAB_EVALUATIONS} times (every 1 ms period) -- at the price of |Δq| = {dq:.2g} rad")
    else:
        profile = (f"Drake ({task.get('drake_integrator')}) takes {task['drake_s'] * 1e3:.1f} ms against jointlab's "
                   f"{task['jointlab_s'] * 1e3:.1f} ms (median of {task['repeats']}): {task['drake_steps']} steps, "
                   f"{task['drake_derivative_evaluations']} derivative evaluations, against jointlab's "
                   f"{JOINTLAB_EVALUATIONS}")
    note = "" if judged else ("|Δq| for information: rtb runs the law continuously (every RK45 stage) at SciPy's "
                              "default tolerances, jointlab holds it over each 1 ms period")
    return target(id, _GOALS[id], value, 1.0, sense=">=", measured=measured, baseline=baseline, profile=profile,
                  note=note)


def peer_targets(*, quick: bool) -> tuple[list[Target], dict]:
    """The peer rows ``peer.rtb.pd_g``, ``peer.drake.pd_g``, ``peer.drake.fbl`` and their details.

    Each task runs on jointlab and the installed peers in one process, taking turns (median of 2
    repeats when ``quick``, else 5, after one warm-up each). A peer not installed gives its rows
    value NaN (missed) with a note. The details dict holds, per task, every time [s], ratio and
    |Δq| [rad], and the versions of the engines.
    """
    repeats = 2 if quick else 5
    have_drake, have_rtb = installed("pydrake"), installed("roboticstoolbox")
    details: dict[str, Any] = {
        "versions": {"drake": _version("drake"), "roboticstoolbox-python": _version("roboticstoolbox-python"),
                     "mujoco": _version("mujoco"), "pin": _version("pin")},
        "agreement_bound_rad": AGREEMENT_BOUND,
        "drake": {"integrators": list(DRAKE_INTEGRATORS), "accuracy": DRAKE_ACCURACY, "control": "ZeroOrderHold 1 ms"},
        "tasks": {},
    }
    if not have_drake:
        details["drake"]["skipped"] = NOT_INSTALLED
    if not have_rtb:
        details["rtb_skipped"] = NOT_INSTALLED
    pd_g = fbl = None
    if have_drake or have_rtb:
        pd_g = compare_task("pd_g", repeats=repeats, with_rtb=have_rtb, with_drake=have_drake)
        details["tasks"]["pd_g"] = pd_g
    if have_drake:
        fbl = compare_task("fbl", repeats=repeats, with_drake=True)
        details["tasks"]["fbl"] = fbl
    rows = [
        _row("peer.rtb.pd_g", pd_g if have_rtb else None, "rtb", judged=False),
        _row("peer.drake.pd_g", pd_g if have_drake else None, "drake", judged=True),
        _row("peer.drake.fbl", fbl, "drake", judged=True),
    ]
    return rows, details


def main() -> None:  # pragma: no cover - a manual run: python -m jointlab.bench.peer [--quick]
    import json
    import sys

    rows, details = peer_targets(quick="--quick" in sys.argv)
    for row in rows:
        m = row.measured
        print(f"{row.id:16s} {row.verdict:6s} value={row.value:.3g} (limit {row.sense} {row.limit:g})  "
              f"ratio={m.get('time_ratio', float('nan')):.3g}  max|Δq|={m.get('max_abs_dq_rad', float('nan')):.3g} rad")
    print(json.dumps(details, indent=1, default=float))


if __name__ == "__main__":  # pragma: no cover
    main()

"""The closed loop: a controller on its model drives the MuJoCo plant, one control step per timestep.

Row k of a :class:`Trajectory` is the state at t_k = k·dt, the reference at t_k and the motor
torque tau_m computed from them, which is then held over [t_k, t_k + dt) (zero-order hold). The
last row's torque is computed and logged but not applied. References are sampled over the whole
horizon before the loop, and every log is preallocated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from jointlab.controllers.base import Controller
from jointlab.errors import ConfigError
from jointlab.plant import Plant
from jointlab.references import Reference

#: A run is declared diverged when a joint speed exceeds this bound [rad/s] (about 160 turns per
#: second: no controller of this lab moves an arm that fast on purpose), or when the state or the
#: torque stops being finite.
MAX_JOINT_SPEED = 1.0e3


@dataclass
class Trajectory:
    """The logged run. Arrays have one row per control step [SI units].

    Attributes:
        t: time [s], shape (N,).
        q, dq: joint positions [rad] and velocities [rad/s], (N, n).
        qd, dqd: reference positions and velocities, (N, n).
        u: motor torque tau_m, the actuator ``ctrl`` [N·m], (N, n).
        tau: joint torque K_r·tau_m [N·m], (N, n).
        extras: controller internals by name (``s``, ``d``), each (N, n).
        complete: False when the run stopped early; the arrays then hold the rows up to the stop.
        failure: why it stopped early, with the step and time.
        failure_kind: the class of the stop: ``"diverged"`` (state not finite or too fast),
            ``"nonfinite_torque"`` (the controller returned NaN/inf, e.g. from a singular model) or
            ``"controller_error"`` (the controller raised a numerical error); None when complete.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    dqd: np.ndarray
    u: np.ndarray
    tau: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    complete: bool = True
    failure: str | None = None
    failure_kind: str | None = None

    @property
    def e(self) -> np.ndarray:
        """Joint error q_d − q [rad], (N, n)."""
        return self.qd - self.q

    @property
    def n(self) -> int:
        return self.q.shape[1]

    def columns(self) -> dict[str, np.ndarray]:
        """The CSV columns, in order: t, q, dq, qd, dqd, e, u, tau, then internals."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        blocks = [("q", self.q), ("dq", self.dq), ("qd", self.qd), ("dqd", self.dqd), ("e", self.e), ("u", self.u), ("tau", self.tau)]
        blocks += sorted(self.extras.items())
        for prefix, arr in blocks:
            for i in range(arr.shape[1]):
                cols[f"{prefix}{i + 1}"] = arr[:, i]
        return cols


def simulate(
    plant: Plant,
    controller: Controller,
    reference: Reference,
    *,
    duration: float,
    q0: np.ndarray,
    dq0: np.ndarray | None = None,
    max_speed: float = MAX_JOINT_SPEED,
) -> Trajectory:
    """Run ``controller`` on ``plant`` for ``duration`` [s] from (q0, dq0), tracking ``reference``.

    Never raises on divergence: a run whose state or torque stops being finite, or whose speed
    exceeds ``max_speed`` [rad/s], returns the rows up to that step with ``complete=False`` and the
    step and time in ``failure``.
    """
    n = plant.n
    if controller.n != n or reference.n != n:
        raise ConfigError(
            f"joint counts differ: plant {n}, controller model {controller.n}, reference {reference.n}"
        )
    dt = plant.timestep
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration: expected a time > 0 s, got {duration!r}")
    steps = int(round(duration / dt))
    rows = steps + 1
    t = np.arange(rows) * dt
    ref = reference.sample(t)
    qd, dqd, ddqd = ref.q, ref.dq, ref.ddq
    q_log = np.empty((rows, n))
    dq_log = np.empty((rows, n))
    u_log = np.empty((rows, n))
    extras = {name: np.empty((rows, n)) for name in controller.internal_names}
    model, data = plant.model, plant.data
    plant.reset(np.asarray(q0, float), None if dq0 is None else np.asarray(dq0, float))
    controller.reset()
    gear = np.asarray(model.actuator_gear[:, 0], dtype=float)
    qpos, qvel, ctrl = data.qpos, data.qvel, data.ctrl
    internals = controller.internals
    failure = kind = None
    last = rows
    for k in range(rows):
        q_log[k] = qpos
        dq_log[k] = qvel
        if not (np.isfinite(q_log[k]).all() and np.isfinite(dq_log[k]).all()) or np.abs(dq_log[k]).max() > max_speed:
            failure = f"state left the bounded region (|dq| > {max_speed:g} rad/s or not finite) at step {k}, t = {t[k]:.3f} s"
            kind, last = "diverged", k
            break
        try:
            tau_m = controller.compute(t[k], q_log[k], dq_log[k], qd[k], dqd[k], ddqd[k])
        except (ArithmeticError, np.linalg.LinAlgError, ValueError, RuntimeError) as exc:
            failure = f"controller {controller.name} raised {type(exc).__name__}: {exc} at step {k}, t = {t[k]:.3f} s"
            kind, last = "controller_error", k
            break
        u_log[k] = tau_m
        for name, arr in extras.items():
            arr[k] = internals[name]
        if not np.isfinite(u_log[k]).all():
            failure = f"controller {controller.name} returned a non-finite torque at step {k}, t = {t[k]:.3f} s"
            kind, last = "nonfinite_torque", k
            break
        if k < steps:
            ctrl[:] = tau_m
            mujoco.mj_step(model, data)
    sl = slice(0, last)
    return Trajectory(
        t=t[sl].copy(),
        q=q_log[sl],
        dq=dq_log[sl],
        qd=qd[sl].copy(),
        dqd=dqd[sl].copy(),
        u=u_log[sl],
        tau=u_log[sl] * gear,
        extras={k: v[sl] for k, v in extras.items()},
        complete=failure is None,
        failure=failure,
        failure_kind=kind,
    )

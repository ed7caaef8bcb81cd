"""Many closed-loop runs at once: ``mujoco.batch.Batch`` steps every plant, one law per controller class.

:func:`simulate_batch` is :func:`jointlab.sim.loop.simulate` for ``nsim`` simulations of one MJCF
model, each with its own controller (of any class, mixed freely) and, optionally, its own plant
fields (``plant_fields={"actuator_gear": ..., "dof_armature": ...}``). Both run the same loop
(:func:`jointlab.sim.loop.run_closed_loop`) and the same laws on (B, n) arrays; only the driver
differs (:class:`BatchDriver` here, ``mj_step`` there). The batch steps each simulation as one
MjData stepped alone, so simulation i of a batch is bit-identical to the single run of its case.

Divergence is per simulation: one whose state stops being finite or exceeds ``max_speed``, or
whose controller returns a non-finite torque or raises, is frozen (zero control, no more steps) and
marked with the step and time, while the others go on.

:func:`simulate_batch_summary` is the streaming form: it keeps running sums instead of the
trajectories, so memory does not grow with the horizon, and returns one :class:`BatchRunSummary`
per simulation (the :class:`~jointlab.sim.metrics.RunMetrics` plus peak motor speed and failure).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

from jointlab.control.base import Controller
from jointlab.errors import ConfigError
from jointlab.plant.chain import Chain, Layout
from jointlab.sim.loop import (mujoco_warnings_to_the_run, CHECK_EVERY, MAX_JOINT_SPEED, FullRecorder, Trajectory, check_duration, check_noise_keys,
                               make_groups, plant_chain, run_closed_loop)
from jointlab.sim.metrics import SETTLING_BAND, RunMetrics, metrics_from_sums, outside_band, row_error, run_metrics
from jointlab.plant.mujoco_plant import Plant
from jointlab.sim.references import Reference

#: Most simulations one batch takes (memory of the full-trajectory form grows with it).
MAX_NSIM = 100_000


# --- results ----------------------------------------------------------------------------------
@dataclass
class BatchTrajectories:
    """Logged runs of a batch, stored time-major: arrays are (rows, nsim, n) [SI units].

    Use :meth:`trajectory` for simulation i as a :class:`~jointlab.sim.loop.Trajectory`, cut at
    its stop when it diverged.

    Attributes:
        t: time [s], (rows,).
        q, dq: joint positions [rad] and velocities [rad/s], (rows, nsim, n).
        qd, dqd: reference positions and velocities, (rows, nsim, n) or (rows, 1, n) when shared.
        u: motor torque tau_m [N·m], (rows, nsim, n).
        gear: the plant's gear ratio per simulation and actuator, (nsim, n).
        extras: controller internals by name, (rows, nsim, n); NaN for simulations without it.
        internal_names: per simulation, the internals its controller logs.
        kept: rows kept per simulation (all rows when complete), (nsim,).
        failures: per simulation, why it stopped early (with step and time), or None.
        failure_kinds: per simulation, the class of the stop (as ``Trajectory.failure_kind``).
        logs, layout: the loop's full rows and their columns (what a realistic plant adds).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    dqd: np.ndarray
    u: np.ndarray
    gear: np.ndarray
    extras: dict[str, np.ndarray]
    internal_names: list[tuple[str, ...]]
    kept: np.ndarray
    failures: list[str | None]
    failure_kinds: list[str | None]
    logs: Any = None
    layout: Any = None

    @property
    def nsim(self) -> int:
        return int(self.q.shape[1])

    @property
    def complete(self) -> np.ndarray:
        """(nsim,) bool: which simulations reached the end."""
        return np.array([f is None for f in self.failures])

    def trajectory(self, i: int) -> Trajectory:
        """Simulation ``i`` as a Trajectory, rows up to its stop."""
        k = int(self.kept[i])
        j = i if self.qd.shape[1] > 1 else 0
        u = self.u[:k, i].copy()
        return Trajectory(
            t=self.t[:k].copy(),
            q=self.q[:k, i].copy(),
            dq=self.dq[:k, i].copy(),
            qd=self.qd[:k, j].copy(),
            dqd=self.dqd[:k, j].copy(),
            u=u,
            tau=u * self.gear[i],
            extras={name: self.extras[name][:k, i].copy() for name in self.internal_names[i]},
            complete=self.failures[i] is None,
            failure=self.failures[i],
            failure_kind=self.failure_kinds[i],
            **self._realism(i, k),
        )

    def _realism(self, i: int, k: int) -> dict[str, Any]:
        if self.logs is None or self.layout is None or self.layout.ideal:  # limits imply a command column
            return {}
        cols = self.logs.columns(self.layout, slice(0, k), i)
        return {name: cols.get(name) for name in ("q_meas", "dq_meas", "u_cmd", "q_motor", "dq_motor", "saturated")}

    def summaries(self) -> list["BatchRunSummary"]:
        """Per-simulation metrics, from the full trajectories (:func:`~jointlab.sim.metrics.run_metrics`)."""
        out = []
        for i in range(self.nsim):
            traj = self.trajectory(i)
            speed = float(np.max(np.abs(traj.dq) * self.gear[i])) if traj.t.size else float("nan")
            out.append(_summary(run_metrics(traj), speed, self.failures[i], traj.t.size, self.t))
        return out


@dataclass(frozen=True)
class BatchRunSummary:
    """One simulation's summary.

    Attributes:
        metrics: as :func:`jointlab.sim.metrics.run_metrics` of its trajectory.
        peak_motor_speed: max over time and joints of K_r|q̇| (plant gear) [rad/s, motor side].
        failure: why it stopped early, or None.
        fail_step: the row it stopped at (-1 when complete). fail_time: its time [s] (NaN).
    """

    metrics: RunMetrics
    peak_motor_speed: float
    failure: str | None
    fail_step: int
    fail_time: float

    @property
    def complete(self) -> bool:
        return self.failure is None


def _summary(metrics: RunMetrics, speed: float, failure: str | None, kept: int, t: np.ndarray) -> BatchRunSummary:
    if failure is None:
        return BatchRunSummary(metrics, speed, None, -1, float("nan"))
    return BatchRunSummary(metrics, speed, failure, int(kept), float(t[kept]))


# --- the plant side -----------------------------------------------------------------------------
class BatchDriver:
    """``nsim`` MuJoCo simulations stepped together by ``mujoco.batch.Batch`` (the interface of
    :class:`jointlab.sim.loop.SingleDriver`)."""

    def __init__(self, batch: Any, substeps: int = 1):
        from mujoco.batch import SimulationError

        self.batch, self.substeps = batch, substeps
        self.qpos, self.qvel, self.ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
        self.StepError = SimulationError

    def step_all(self) -> None:
        """Advance every simulation one control period (``substeps`` MuJoCo steps)."""
        self.batch.step(None, self.substeps)

    def step(self, ids: np.ndarray) -> None:
        """Advance the simulations ``ids`` one control period."""
        self.batch.step(ids, self.substeps)

    def errors_of(self, exc: Exception) -> dict[int, str]:
        """{simulation: MuJoCo's message} for the simulations a step refused."""
        return {int(i): self.batch.error(int(i)) for i in exc.ids}

    def alarms(self) -> list[str]:
        """The batch reports a refused step by raising (``StepError``), not by warnings: none."""
        return []


# --- running sums instead of rows ---------------------------------------------------------------
class SummaryRecorder:
    """Keeps one block of rows at a time and folds it into per-simulation running sums, the pieces
    :func:`~jointlab.sim.metrics.metrics_from_sums` turns into each simulation's metrics (the same
    definitions as :func:`~jointlab.sim.metrics.run_metrics` of the full trajectory)."""

    def __init__(self, rows: int, size: int, layout: Layout, width: int, qd: np.ndarray, gear: np.ndarray,
                 band: float):
        m, n = min(CHECK_EVERY, rows), layout.n
        self.XU = np.empty((m, size, width))
        self.X, self.U = self.XU[:, :, : 2 * n], self.XU[:, :, layout.segment("u")]
        sat = layout.segment("saturated")
        self.S = self.XU[:, :, sat] if sat is not None else None
        self.saturated_rows = np.zeros((size, n)) if sat is not None else None
        self.n, self.qd, self.gear, self.band = n, qd, gear, band
        self.sum_e2 = np.zeros((size, n))
        self.max_e = np.zeros(size)
        self.final_e = np.full(size, np.nan)
        self.last_out = np.full(size, -1, dtype=int)
        self.effort = np.zeros(size)
        self.peak_u = np.zeros(size)
        self.peak_speed = np.zeros(size)

    def block(self, start: int, length: int) -> np.ndarray:
        return self.XU[:length]

    def fold(self, start: int, stop: int, kept: np.ndarray) -> None:
        """Add rows [start, stop) of each simulation, up to the row it stopped at."""
        n = self.n
        for r in range(stop - start):
            k = start + r
            running = kept > k
            if not running.any():
                break
            ok = slice(None) if running.all() else running  # a slice: every simulation, in place
            q, dq, u = self.X[r, :, :n], self.X[r, :, n:], self.U[r]
            qd = self.qd[k]
            e = (qd if qd.shape[0] > 1 else qd[0]) - q
            abs_e = row_error(e)
            if self.S is not None:
                self.saturated_rows[ok] += self.S[r][ok]
            self.sum_e2[ok] += (e * e)[ok]
            self.max_e[ok] = np.maximum(self.max_e[ok], abs_e[ok])
            self.final_e[ok] = abs_e[ok]
            self.last_out[running & outside_band(e, self.band)] = k
            self.effort[ok] += (u * u).sum(axis=1)[ok]
            self.peak_u[ok] = np.maximum(self.peak_u[ok], np.abs(u).max(axis=1)[ok])
            self.peak_speed[ok] = np.maximum(self.peak_speed[ok], (np.abs(dq) * self.gear).max(axis=1)[ok])

    def metrics(self, i: int, t: np.ndarray, kept: int, complete: bool, failure_kind: str | None) -> RunMetrics:
        """Simulation ``i``'s metrics over its ``kept`` rows."""
        return metrics_from_sums(
            t=t, rows=kept, n=self.n, sum_e2=self.sum_e2[i], max_error=self.max_e[i], final_error=self.final_e[i],
            last_outside=int(self.last_out[i]), sum_u2=self.effort[i], peak_torque=self.peak_u[i],
            complete=complete, failure=failure_kind or "",
            saturated_rows=None if self.saturated_rows is None else self.saturated_rows[i])


# --- the loop ---------------------------------------------------------------------------------
@dataclass
class _Setup:
    mj_model: mujoco.MjModel
    batch: Any
    nsim: int
    n: int
    rows: int
    steps: int
    t: np.ndarray
    samples: list
    qd: np.ndarray
    dqd: np.ndarray
    gear: np.ndarray
    controllers: list
    names: list[tuple[str, ...]] = field(default_factory=list)
    dt: float = 1e-3
    substeps: int = 1
    chain: Chain | None = None


def _per_sim_vector(name: str, value: Any, nsim: int, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape == (n,):
        arr = np.broadcast_to(arr, (nsim, n))
    if arr.shape != (nsim, n):
        raise ConfigError(f"{name}: expected shape ({n},) or ({nsim}, {n}), got {arr.shape}")
    return arr


def _setup(model, controllers, reference, *, duration, q0, dq0, plant_fields, nthread, noise_keys) -> _Setup:
    from mujoco.batch import Batch

    mj_model = model.model if isinstance(model, Plant) else model
    if not isinstance(mj_model, mujoco.MjModel):
        raise ConfigError(f"model: expected a Plant or an MjModel, got {type(model).__name__}")
    controllers = list(controllers)
    nsim = len(controllers)
    if not 1 <= nsim <= MAX_NSIM:
        raise ConfigError(f"controllers: expected 1 to {MAX_NSIM} controllers (one per simulation), got {nsim}")
    n = model.n if isinstance(model, Plant) else int(mj_model.nv)
    if mj_model.nu != n:
        raise ConfigError(f"model: expected one actuator per joint, got {mj_model.nu} actuators for {n} joints")
    refs = list(reference) if isinstance(reference, (list, tuple)) else [reference]
    if len(refs) not in (1, nsim):
        raise ConfigError(f"reference: expected one reference or {nsim} (one per simulation), got {len(refs)}")
    for i, c in enumerate(controllers):
        if not isinstance(c, Controller):
            raise ConfigError(f"controllers[{i}]: expected a Controller, got {type(c).__name__}")
        if c.n != n:
            raise ConfigError(f"controllers[{i}]: joint counts differ: plant {n}, controller model {c.n}")
    for i, r in enumerate(refs):
        if r.n != n:
            raise ConfigError(f"reference[{i}]: joint counts differ: plant {n}, reference {r.n}")
    substeps = model.substeps if isinstance(model, Plant) else 1
    dt = model.control_period if isinstance(model, Plant) else float(mj_model.opt.timestep)
    check_duration(duration)
    if not (isinstance(nthread, int) and not isinstance(nthread, bool) and nthread >= 0):
        raise ConfigError(f"nthread: expected a whole number >= 0 (0: all cores), got {nthread!r}")
    steps = int(round(duration / dt))
    rows = steps + 1
    t = np.arange(rows) * dt
    samples = [r.sample(t) for r in refs]
    qd = np.stack([s.q for s in samples], axis=1)  # (rows, nref, n)
    dqd = np.stack([s.dq for s in samples], axis=1)
    q0 = _per_sim_vector("q0", q0, nsim, n)
    dq0 = _per_sim_vector("dq0", np.zeros(n) if dq0 is None else dq0, nsim, n)

    batch = Batch(mj_model, nsim, nthread)
    fields_set = False
    for name, value in (plant_fields or {}).items():
        if not hasattr(mj_model, name):
            raise ConfigError(f"plant_fields.{name}: not a field of MjModel")
        target = batch.expand(name)
        value = np.asarray(value, dtype=target.dtype)
        if value.shape == target.shape[1:]:
            value = np.broadcast_to(value, target.shape)
        if value.shape != target.shape:
            raise ConfigError(f"plant_fields.{name}: expected shape {target.shape[1:]} or {target.shape}, got {value.shape}")
        target[...] = value
        fields_set = True
    if fields_set:
        batch.set_const()
    gear_field = batch.expanded("actuator_gear")
    gear = np.array(gear_field[:, :, 0] if gear_field is not None else np.broadcast_to(mj_model.actuator_gear[:, 0], (nsim, n)))

    # as Plant.reset: defaults, then the state, then mj_forward
    batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE.value)
    if isinstance(model, Plant):  # the arm's joints, and the rotors of an elastic drive with them
        full = [model.full_state(q0[i], dq0[i]) for i in range(nsim)]
        batch.bind("qpos")[:] = np.stack([f[0] for f in full])
        batch.bind("qvel")[:] = np.stack([f[1] for f in full])
    else:
        batch.bind("qpos")[:] = q0
        batch.bind("qvel")[:] = dq0
    batch.forward()
    keys = check_noise_keys(noise_keys, nsim)
    chain = plant_chain(model, nsim, keys) if isinstance(model, Plant) else Chain.ideal(mj_model.actuator_gear[:, 0], dt, nsim)
    return _Setup(mj_model, batch, nsim, n, rows, steps, t, samples, qd, dqd, gear, controllers,
                  [tuple(c.internal_names) for c in controllers], dt, substeps, chain)


def _run(setup: _Setup, *, max_speed: float, record: bool, band: float):
    """The closed loop (:func:`~jointlab.sim.loop.run_closed_loop`) on the batch driver."""
    s = setup
    nsim, n, rows, t = s.nsim, s.n, s.rows, s.t
    layout = s.chain.layout
    groups, xu, columns = make_groups(s.controllers, s.samples, rows, layout)
    dt = s.dt
    if record:
        recorder = FullRecorder(rows, nsim, xu.shape[1], n, columns)
    else:
        recorder = SummaryRecorder(rows, nsim, layout, xu.shape[1], s.qd, s.gear, band)
    with mujoco_warnings_to_the_run():  # MuJoCo's warnings end the runs they concern, named in their failure
        res = run_closed_loop(BatchDriver(s.batch, s.substeps), groups, xu, recorder, size=nsim, n=n, rows=rows, dt=dt,
                              max_speed=max_speed, chain=s.chain)
    kept, failures, kinds = res.kept, res.failures, res.failure_kinds
    if record:
        XU = recorder.XU
        return BatchTrajectories(
            t=t, q=XU[:, :, :n], dq=XU[:, :, n:2 * n], qd=s.qd, dqd=s.dqd, u=XU[:, :, layout.segment("u")], gear=s.gear,
            extras=recorder.extras, internal_names=s.names, kept=kept, failures=failures, failure_kinds=kinds,
            logs=recorder, layout=layout,
        )
    out = []
    for i in range(nsim):
        k = int(kept[i])
        speed = float(recorder.peak_speed[i]) if k else float("nan")
        out.append(_summary(recorder.metrics(i, t, k, failures[i] is None, kinds[i]), speed, failures[i], k, t))
    return out


def simulate_batch(
    model: Plant | mujoco.MjModel,
    controllers: Sequence[Controller],
    reference: Reference | Sequence[Reference],
    *,
    duration: float,
    q0: Any,
    dq0: Any = None,
    plant_fields: Mapping[str, Any] | None = None,
    nthread: int = 2,
    max_speed: float = MAX_JOINT_SPEED,
    noise_keys: Sequence[int | None] | None = None,
) -> BatchTrajectories:
    """Run ``controllers[i]`` on simulation i of ``model`` for ``duration`` [s], all at once.

    Args:
        model: the plant (a :class:`~jointlab.plant.mujoco_plant.Plant`, whose options set the control period
            and substeps, or a bare MjModel: one step of its timestep a period); every simulation starts
            from its defaults. One actuator per joint, ``ctrl`` = tau_m [N·m].
        controllers: one per simulation, any classes, mixed.
        reference: one for all simulations, or one per simulation.
        q0, dq0: initial state [rad], [rad/s]: (n,) for all, or (nsim, n).
        plant_fields: MjModel fields with per-simulation values, name -> (nsim, ...) array (or one
            value for all), e.g. ``actuator_gear`` (nsim, nu, 6) and ``dof_armature`` (nsim, nv);
            derived constants are recomputed (``set_const``).
        nthread: threads of the batch (0: all cores).
        max_speed: a simulation whose joint speed exceeds it [rad/s] is stopped as diverged.
        noise_keys: per simulation, the key of its sensor noise beside the plant's seed (e.g. its
            mismatch draw's seed; None: the seed alone): Monte Carlo draws then read different
            noise, and member i reads what :func:`~jointlab.sim.loop.simulate` with ``noise_key``
            = ``noise_keys[i]`` reads.

    Returns:
        The logged runs; ``trajectory(i)`` equals :func:`jointlab.sim.loop.simulate` of case i
        bit for bit (the same loop and the same law).
    """
    setup = _setup(model, controllers, reference, duration=duration, q0=q0, dq0=dq0, plant_fields=plant_fields, nthread=nthread,
                   noise_keys=noise_keys)
    return _run(setup, max_speed=max_speed, record=True, band=SETTLING_BAND)


def simulate_batch_summary(
    model: Plant | mujoco.MjModel,
    controllers: Sequence[Controller],
    reference: Reference | Sequence[Reference],
    *,
    duration: float,
    q0: Any,
    dq0: Any = None,
    plant_fields: Mapping[str, Any] | None = None,
    nthread: int = 2,
    max_speed: float = MAX_JOINT_SPEED,
    band: float = SETTLING_BAND,
    noise_keys: Sequence[int | None] | None = None,
) -> list[BatchRunSummary]:
    """As :func:`simulate_batch`, but keeps running sums only: one summary per simulation.

    Memory is O(nsim·n) whatever the horizon. The metrics equal those of
    :func:`jointlab.sim.metrics.run_metrics` on the full trajectory up to summation order (~1e-15
    relative); ``band`` is the settling band [rad]; ``noise_keys`` as :func:`simulate_batch`'s.
    """
    setup = _setup(model, controllers, reference, duration=duration, q0=q0, dq0=dq0, plant_fields=plant_fields, nthread=nthread,
                   noise_keys=noise_keys)
    return _run(setup, max_speed=max_speed, record=False, band=band)

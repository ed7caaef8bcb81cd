"""The one entry point of closed-loop runs: :func:`simulate`, one controller or many, every row kept
or running sums only, always :class:`~jointlab.sim.runs.Runs`.

A single run is a batch of one. Every run goes through the one loop
(:func:`jointlab.sim.loop.run_closed_loop`) and the same laws on (B, n) arrays; only the driver
that steps the plants is chosen here: :class:`~jointlab.sim.loop.SingleDriver` (the plant's own
``MjData`` and ``mj_step``) for one run on a :class:`~jointlab.plant.mujoco_plant.Plant` without
per-simulation fields, :class:`~jointlab.sim.batch.BatchDriver` (``mujoco.batch.Batch``) otherwise.
A batch of one would give the same bits (both drivers read MuJoCo's warning counters the same
way), but costs more a period at nsim = 1 than ``mj_step`` (docs/architecture.md gives the figures).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import mujoco
import numpy as np

from jointlab.control.base import Controller
from jointlab.errors import ConfigError
from jointlab.plant.chain import Chain
from jointlab.plant.mujoco_plant import Plant
from jointlab.sim.batch import BatchDriver, SummaryRecorder, make_batch
from jointlab.sim.loop import (MAX_JOINT_SPEED, FullRecorder, SingleDriver, check_duration, check_noise_keys, make_groups,
                               mujoco_warnings_to_the_run, plant_chain, run_closed_loop)
from jointlab.sim.metrics import SETTLING_BAND
from jointlab.sim.references import Reference
from jointlab.sim.runs import KEEP, Runs, RunSummary

#: Most simulations one call takes (memory of the full-trajectory form grows with it).
MAX_NSIM = 100_000


def simulate(
    model: Plant | mujoco.MjModel,
    controllers: Controller | Sequence[Controller],
    reference: Reference | Sequence[Reference],
    *,
    duration: float,
    q0: Any,
    dq0: Any = None,
    plant_fields: Mapping[str, Any] | None = None,
    keep: str = "trajectories",
    band: float = SETTLING_BAND,
    nthread: int = 2,
    max_speed: float = MAX_JOINT_SPEED,
    noise_keys: Sequence[int | None] | None = None,
) -> Runs:
    """Run ``controllers[i]`` on simulation i of ``model`` for ``duration`` [s], all at once.

    Args:
        model: the plant (a :class:`~jointlab.plant.mujoco_plant.Plant`, whose options set the
            control period, substeps, sensors and drives, or a bare MjModel: one step of its
            timestep a period, ideal sensing and drives). One actuator per joint, ``ctrl`` = tau_m [N·m].
        controllers: one Controller (a batch of one) or a sequence of them, one per simulation,
            any classes, mixed.
        reference: one for all simulations, or one per simulation.
        q0, dq0: initial state [rad], [rad/s]: (n,) for all, or (nsim, n); dq0 None is at rest.
        plant_fields: MjModel fields with per-simulation values, name -> (nsim, ...) array (or one
            value for all), e.g. ``actuator_gear`` (nsim, nu, 6) and ``dof_armature`` (nsim, nv);
            derived constants are recomputed (``set_const``).
        keep: ``"trajectories"`` (every row) or ``"summaries"`` (running sums only, memory
            O(nsim·n) whatever the horizon: ``runs.summaries()`` holds the metrics, ``runs[i]`` is refused).
        band: the settling band of the streamed summaries [rad] (``keep="summaries"``).
        nthread: threads of a batch (0: all cores).
        max_speed: a simulation whose joint speed exceeds it [rad/s] is stopped as diverged.
        noise_keys: per simulation, the key of its sensor noise beside the plant's ``seed`` (e.g.
            its mismatch draw's seed; None: the seed alone): Monte Carlo draws then read different
            noise, and a member reads what its single run with the same key reads.

    Returns:
        The runs: ``runs[i]`` is member i as a :class:`~jointlab.sim.loop.Trajectory`, equal bit
        for bit to the run of its case alone (the same loop and the same law). Never raises on a
        failed run: one whose state or torque stops being finite, whose speed exceeds
        ``max_speed`` or whose controller raises a numerical error is frozen at its first bad row
        and marked with the step and time (``failures``), while the others go on.

    Raises:
        ConfigError: one line naming the argument, the value and what was expected.
    """
    case = _case(model, controllers, reference, duration=duration, q0=q0, dq0=dq0, plant_fields=plant_fields,
                 keep=keep, band=band, nthread=nthread, max_speed=max_speed, noise_keys=noise_keys)
    return _run(case)


@dataclass
class _Case:
    """A checked call: what the loop runs, the references sampled, the initial states per simulation."""

    model: Plant | mujoco.MjModel
    controllers: list[Controller]
    samples: list
    qd: np.ndarray  # (rows, nref, n)
    dqd: np.ndarray
    q0: np.ndarray  # (nsim, n)
    dq0: np.ndarray
    dt: float
    rows: int
    t: np.ndarray
    plant_fields: Mapping[str, Any] | None
    keep: str
    band: float
    nthread: int
    max_speed: float
    noise_keys: list[int | None] | None

    @property
    def nsim(self) -> int:
        return len(self.controllers)

    @property
    def n(self) -> int:
        return self.q0.shape[1]


def _per_sim_vector(name: str, value: Any, nsim: int, n: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected numbers, shape ({n},) or ({nsim}, {n}), got {value!r}") from None
    if arr.shape == (n,):
        arr = np.broadcast_to(arr, (nsim, n))
    if arr.shape != (nsim, n):
        raise ConfigError(f"{name}: expected shape ({n},) or ({nsim}, {n}), got {arr.shape}")
    return arr


def _controllers(model: Any, controllers: Any) -> tuple[list[Controller], int]:
    """The controllers as a list, and the plant's joint count, checked against each other."""
    if not isinstance(model, (Plant, mujoco.MjModel)):
        raise ConfigError(f"model: expected a Plant or an MjModel, got {type(model).__name__}")
    mj_model = model.model if isinstance(model, Plant) else model
    n = model.n if isinstance(model, Plant) else int(mj_model.nv)
    if mj_model.nu != n:
        raise ConfigError(f"model: expected one actuator per joint, got {mj_model.nu} actuators for {n} joints")
    one = isinstance(controllers, Controller)
    if not one and not isinstance(controllers, (list, tuple)):
        raise ConfigError(f"controllers: expected a Controller or a sequence of them, got {type(controllers).__name__}")
    ctrls = [controllers] if one else list(controllers)
    if not 1 <= len(ctrls) <= MAX_NSIM:
        raise ConfigError(f"controllers: expected 1 to {MAX_NSIM} controllers (one per simulation), got {len(ctrls)}")
    for i, c in enumerate(ctrls):
        where = "controllers" if one else f"controllers[{i}]"
        if not isinstance(c, Controller):
            raise ConfigError(f"{where}: expected a Controller, got {type(c).__name__}")
        if c.n != n:
            raise ConfigError(f"{where}: joint counts differ: plant {n}, controller model {c.n}")
    return ctrls, n


def _case(model, controllers, reference, *, duration, q0, dq0, plant_fields, keep, band, nthread, max_speed,
          noise_keys) -> _Case:
    """Every argument of :func:`simulate` checked (ConfigError, one line each), the references sampled."""
    ctrls, n = _controllers(model, controllers)
    nsim = len(ctrls)
    refs = list(reference) if isinstance(reference, (list, tuple)) else [reference]
    if len(refs) not in (1, nsim):
        raise ConfigError(f"reference: expected one reference or {nsim} (one per simulation), got {len(refs)}")
    for i, r in enumerate(refs):
        if not (callable(getattr(r, "sample", None)) and hasattr(r, "n")):  # a Reference, or one written alike
            raise ConfigError(f"reference[{i}]: expected a Reference, got {type(r).__name__}")
        if r.n != n:
            raise ConfigError(f"reference[{i}]: joint counts differ: plant {n}, reference {r.n}")
    check_duration(duration)
    if keep not in KEEP:
        raise ConfigError(f"keep: expected one of {', '.join(map(repr, KEEP))}, got {keep!r}")
    for name, value in (("band", band), ("max_speed", max_speed)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not value > 0:
            raise ConfigError(f"{name}: expected a number > 0, got {value!r}")
    if not (isinstance(nthread, int) and not isinstance(nthread, bool) and nthread >= 0):
        raise ConfigError(f"nthread: expected a whole number >= 0 (0: all cores), got {nthread!r}")
    if plant_fields is not None and not isinstance(plant_fields, Mapping):
        raise ConfigError(f"plant_fields: expected a mapping of MjModel field names to values, got {type(plant_fields).__name__}")
    dt = model.control_period if isinstance(model, Plant) else float(model.opt.timestep)
    rows = int(round(duration / dt)) + 1
    t = np.arange(rows) * dt
    samples = [r.sample(t) for r in refs]
    return _Case(
        model=model, controllers=ctrls, samples=samples,
        qd=np.stack([s.q for s in samples], axis=1), dqd=np.stack([s.dq for s in samples], axis=1),
        q0=_per_sim_vector("q0", q0, nsim, n), dq0=_per_sim_vector("dq0", np.zeros(n) if dq0 is None else dq0, nsim, n),
        dt=dt, rows=rows, t=t, plant_fields=plant_fields or None, keep=keep, band=float(band), nthread=nthread,
        max_speed=float(max_speed), noise_keys=check_noise_keys(noise_keys, nsim),
    )


def _driver(case: _Case) -> tuple[Any, np.ndarray, Chain]:
    """The driver of the case's plants, their gear ratios (nsim, n) and the sensor/actuator chain."""
    model, nsim = case.model, case.nsim
    if isinstance(model, Plant) and nsim == 1 and case.plant_fields is None:
        driver = SingleDriver(model, case.q0[0], case.dq0[0])
        gear = np.asarray(model.model.actuator_gear[:, 0], dtype=float)[None].copy()
    else:
        batch, gear = make_batch(model, nsim, case.nthread, case.plant_fields, case.q0, case.dq0)
        driver = BatchDriver(batch, model.model if isinstance(model, Plant) else model,
                             model.substeps if isinstance(model, Plant) else 1)
    if isinstance(model, Plant):
        chain = plant_chain(model, nsim, case.noise_keys)
    else:
        chain = Chain.ideal(model.actuator_gear[:, 0], case.dt, nsim)
    return driver, gear, chain


def _run(case: _Case) -> Runs:
    """The closed loop (:func:`~jointlab.sim.loop.run_closed_loop`) of a checked case, kept as asked."""
    driver, gear, chain = _driver(case)
    nsim, n, rows, t = case.nsim, case.n, case.rows, case.t
    layout = chain.layout
    groups, xu, columns = make_groups(case.controllers, case.samples, rows, layout)
    if case.keep == "trajectories":
        recorder = FullRecorder(rows, nsim, xu.shape[1], n, columns)
    else:
        recorder = SummaryRecorder(rows, nsim, layout, xu.shape[1], case.qd, gear, case.band)
    with mujoco_warnings_to_the_run():  # MuJoCo's warnings end the runs they concern, named in their failure
        res = run_closed_loop(driver, groups, xu, recorder, size=nsim, n=n, rows=rows, dt=case.dt,
                              max_speed=case.max_speed, chain=chain)
    kept, failures, kinds = res.kept, res.failures, res.failure_kinds
    common = dict(t=t, gear=gear, kept=kept, failures=failures, failure_kinds=kinds,
                  internal_names=[tuple(c.internal_names) for c in case.controllers], keep=case.keep)
    if case.keep == "trajectories":
        XU = recorder.XU
        return Runs(**common, q=XU[:, :, :n], dq=XU[:, :, n:2 * n], qd=case.qd, dqd=case.dqd,
                    u=XU[:, :, layout.segment("u")], extras=recorder.extras, logs=recorder, layout=layout)
    streamed = []
    for i in range(nsim):
        k = int(kept[i])
        speed = float(recorder.peak_speed[i]) if k else float("nan")
        streamed.append(RunSummary.of(recorder.metrics(i, t, k, failures[i] is None, kinds[i]), speed, failures[i], k, t))
    return Runs(**common, layout=layout, streamed=streamed)

"""The plant side of many runs at once: ``mujoco.batch.Batch`` steps every simulation of one MJCF
model, each with its own plant fields if asked; and the streaming recorder that keeps running sums
instead of rows.

:func:`jointlab.sim.simulate` drives it (:class:`BatchDriver`, the batch built by :func:`make_batch`)
through the one loop (:func:`jointlab.sim.loop.run_closed_loop`). The batch steps each simulation
as one MjData stepped alone, so member i of a batch is bit-identical to the single run of its case.
:class:`SummaryRecorder` folds each block of rows into per-simulation sums, the pieces
:func:`~jointlab.sim.metrics.metrics_from_sums` turns into the metrics (``keep="summaries"``), so
memory does not grow with the horizon.
"""

from __future__ import annotations

from typing import Any, Mapping

import mujoco
import numpy as np

from jointlab.errors import ConfigError
from jointlab.plant.chain import Layout
from jointlab.plant.mujoco_plant import Plant
from jointlab.sim.loop import CHECK_EVERY
from jointlab.sim.metrics import RunMetrics, metrics_from_sums, outside_band, row_error


# --- the plant side -----------------------------------------------------------------------------
class BatchDriver:
    """``nsim`` MuJoCo simulations of ``model`` stepped together by ``mujoco.batch.Batch`` (the
    interface of :class:`jointlab.sim.loop.SingleDriver`)."""

    def __init__(self, batch: Any, model: mujoco.MjModel, substeps: int = 1):
        from mujoco.batch import SimulationError

        self.batch, self.substeps = batch, substeps
        self.qpos, self.qvel, self.ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
        self.StepError = SimulationError
        self._data = mujoco.MjData(model)  # one simulation's state, read back for its warning counters
        self._numbers = self._data.warning.number  # a view of them
        self._names = [mujoco.mjtWarning(i).name for i in range(self._numbers.size)]
        self._counts = np.zeros((batch.nsim, self._numbers.size), dtype=self._numbers.dtype)

    def step_all(self) -> None:
        """Advance every simulation one control period (``substeps`` MuJoCo steps)."""
        self.batch.step(None, self.substeps)

    def step(self, ids: np.ndarray) -> None:
        """Advance the simulations ``ids`` one control period."""
        self.batch.step(ids, self.substeps)

    def errors_of(self, exc: Exception) -> dict[int, str]:
        """{simulation: MuJoCo's message} for the simulations a step refused."""
        return {int(i): self.batch.error(int(i)) for i in exc.ids}

    def alarms(self, live: np.ndarray) -> dict[int, list[str]]:
        """{simulation: the MuJoCo warnings (``mjWARN_...``) that fired since the last call} for the
        ``live`` simulations (B,) bool: as ``mj_step`` does for one MjData, a step of the batch
        zeroes a bad control and resets the state after a bad acceleration without raising, and
        counts it in that simulation's warnings (read back with ``Batch.get_data``)."""
        fired: dict[int, list[str]] = {}
        data, numbers, counts = self._data, self._numbers, self._counts
        for sim in np.flatnonzero(live).tolist():
            self.batch.get_data(sim, data)
            changed = np.flatnonzero(numbers != counts[sim])
            if changed.size:
                counts[sim] = numbers
                fired[sim] = [self._names[i] for i in changed]
        return fired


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


# --- building the batch ---------------------------------------------------------------------------
def make_batch(model: Plant | mujoco.MjModel, nsim: int, nthread: int, plant_fields: Mapping[str, Any] | None,
               q0: np.ndarray, dq0: np.ndarray) -> tuple[Any, np.ndarray]:
    """``nsim`` simulations of ``model`` from (q0[i], dq0[i]) [rad, rad/s] ((nsim, n) each), with the
    per-simulation MjModel fields ``plant_fields`` (name -> (nsim, ...) or one value for all;
    derived constants recomputed by ``set_const``). Returns the batch and the gear ratio of each
    simulation and actuator, (nsim, n). ConfigError naming ``plant_fields.<name>`` for a field
    MjModel lacks or a value of the wrong shape."""
    from mujoco.batch import Batch

    mj_model = model.model if isinstance(model, Plant) else model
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
    n = q0.shape[1]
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
    return batch, gear

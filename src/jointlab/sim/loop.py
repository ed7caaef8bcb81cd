"""The closed loop, once: controllers on their models drive the MuJoCo plant, one control period a row.

Row k of a run is the state at t_k = k·dt, the reference at t_k and the motor torque tau_m computed
from them, which is then held over [t_k, t_k + dt) (zero-order hold). The last row's torque is
computed and logged but not applied. References are sampled over the whole horizon before the
loop, and every log is preallocated.

One control period, the same code for one run and for a batch (:func:`run_closed_loop`)::

    plant state ──► measure ──► law of each controller class (B, n) ──► actuate ──► log ──► plant step

The one entry point, :func:`jointlab.sim.simulate`, builds it and returns
:class:`~jointlab.sim.runs.Runs`; a :class:`Trajectory` is one member of those runs.

A *driver* holds the plant side: :class:`SingleDriver` steps one ``MjData`` with ``mj_step`` (the
driver of a run of one), :class:`jointlab.sim.batch.BatchDriver` many with ``mujoco.batch``; both
expose (B, ·) views of ``qpos``, ``qvel`` and ``ctrl``. The *chain* (:class:`~jointlab.plant.chain.Chain`) is the one way
the loop reads the state and writes the torque: sensors and drives of a realistic plant, the exact
state and the torque as commanded on the ideal one. A *recorder* keeps the rows:
:class:`FullRecorder` every row, the batch's summary recorder running sums only. Divergence is
checked every :data:`CHECK_EVERY` rows and placed at its exact row (:func:`_check_block`); a stopped
simulation is frozen (zero torque, no more steps) while the others go on.
"""

from __future__ import annotations

import contextlib
import functools
import math
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping, Sequence

import mujoco
import numpy as np

from jointlab.control.base import CONTROLLER_ERRORS, Controller, LawParams, stack_setups
from jointlab.errors import ConfigError
from jointlab.plant.chain import Chain, Layout
from jointlab.plant.mujoco_plant import Plant

#: A run is declared diverged when a joint speed exceeds this bound [rad/s] (about 160 turns per
#: second: no controller of this lab moves an arm that fast on purpose), or when the state or the
#: torque stops being finite.
MAX_JOINT_SPEED = 1.0e3

#: Rows between two checks for divergence in the loop; a detected stop is placed at its exact row.
CHECK_EVERY = 64

#: MuJoCo's bound on a control (mjMAXVAL) [N·m]: a larger one is zeroed with mjWARN_BADCTRL.
MUJOCO_MAX_CONTROL = 1e10


def warning_kind(name: str) -> str:
    """The failure kind of a MuJoCo warning: ``mjWARN_BADCTRL`` -> ``"mujoco_badctrl"``."""
    return "mujoco_" + name.removeprefix("mjWARN_").lower()


def at_step(k: int, t: float) -> str:
    """Where a run stopped: ``at step k, t = ... s``."""
    return f"at step {k}, t = {t:.3f} s"


def diverged_reason(max_speed: float) -> str:
    """Why a run whose state left the bounded region stopped (the one wording of it)."""
    return f"state left the bounded region (|dq| > {max_speed:g} rad/s or not finite)"


@dataclass
class Trajectory:
    """One logged run, a member of :class:`~jointlab.sim.runs.Runs` (``runs[i]``). Arrays have one
    row per control step [SI units].

    Attributes:
        t: time [s], shape (N,).
        q, dq: joint positions [rad] and velocities [rad/s], (N, n).
        qd, dqd: reference positions and velocities, (N, n).
        u: motor torque tau_m, the actuator ``ctrl`` [N·m], (N, n).
        tau: joint torque K_r·tau_m [N·m], (N, n).
        extras: controller internals by name (``s``, ``d``), each (N, n).
        q_meas, dq_meas: what the controller measured, when sensing is not exact (else None).
        u_cmd: the commanded motor torque, when the plant received another (delay, limits).
        q_motor, dq_motor: rotor angle / K_r and its rate [rad, rad/s], with elastic joints.
        saturated: (N, n) bool, where the drive limited the torque (None without limits).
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
    q_meas: np.ndarray | None = None
    dq_meas: np.ndarray | None = None
    u_cmd: np.ndarray | None = None
    q_motor: np.ndarray | None = None
    dq_motor: np.ndarray | None = None
    saturated: np.ndarray | None = None

    @property
    def e(self) -> np.ndarray:
        """Joint error q_d − q [rad], (N, n)."""
        return self.qd - self.q

    @property
    def n(self) -> int:
        return self.q.shape[1]

    def columns(self) -> dict[str, np.ndarray]:
        """The CSV columns, in order: t, q, dq, qd, dqd, e, u, tau, then what a realistic plant adds
        (q_meas, dq_meas, u_cmd, q_motor, dq_motor), then internals."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        blocks = [("q", self.q), ("dq", self.dq), ("qd", self.qd), ("dqd", self.dqd), ("e", self.e), ("u", self.u), ("tau", self.tau)]
        blocks += [(name, arr) for name, arr in (("q_meas", self.q_meas), ("dq_meas", self.dq_meas), ("u_cmd", self.u_cmd),
                                                  ("q_motor", self.q_motor), ("dq_motor", self.dq_motor)) if arr is not None]
        blocks += sorted(self.extras.items())
        for prefix, arr in blocks:
            for i in range(arr.shape[1]):
                cols[f"{prefix}{i + 1}"] = arr[:, i]
        return cols


# --- the plant side -------------------------------------------------------------------------------
class _NeverRaised(Exception):
    """mj_step reports trouble through warnings, never by raising."""


class SingleDriver:
    """One MuJoCo plant, stepped with ``mj_step``; its state seen as a batch of one.

    Drivers expose (B, nq), (B, nv), (B, n) views ``qpos``, ``qvel``, ``ctrl``; ``step_all()`` and
    ``step(ids)`` advance every or some simulations one period, raising ``StepError`` for
    simulations MuJoCo refused (``errors_of`` maps it to {simulation: message}); ``alarms(live)``
    maps each running simulation whose MuJoCo warnings fired since the last call to their names.
    One period is ``plant.substeps`` MuJoCo steps.
    """

    StepError = _NeverRaised

    def __init__(self, plant: Plant, q0: np.ndarray, dq0: np.ndarray | None):
        self.model, self.data = plant.model, plant.data
        plant.reset(np.asarray(q0, float), None if dq0 is None else np.asarray(dq0, float))
        self.qpos = self.data.qpos.reshape(1, -1)  # views of MjData's own memory (all joints, rotors too)
        self.qvel = self.data.qvel.reshape(1, -1)
        self.ctrl = self.data.ctrl.reshape(1, plant.n)
        self.substeps = plant.substeps
        self.step_all = functools.partial(mujoco.mj_step, self.model, self.data, self.substeps)
        self._numbers = self.data.warning.number  # a view of MjData's warning counters
        self._names = [mujoco.mjtWarning(i).name for i in range(self._numbers.size)]
        self._counts = self._numbers.copy()

    def step(self, ids: np.ndarray) -> None:
        """Advance the one simulation one period (``ids`` is [0] while it runs)."""
        self.step_all()

    def errors_of(self, exc: Exception) -> dict[int, str]:  # pragma: no cover - never raised
        return {}

    def alarms(self, live: np.ndarray) -> dict[int, list[str]]:
        """{0: the MuJoCo warnings (``mjWARN_...``) that fired since the last call}, or {} when
        none did (``live``: the (1,) running flag): MuJoCo zeroes a bad control and resets the
        state after a bad position, velocity or acceleration, silently."""
        changed = np.flatnonzero(self._numbers != self._counts)
        if not changed.size:
            return {}
        self._counts[:] = self._numbers
        return {0: [self._names[i] for i in changed]} if live[0] else {}


# --- the rows kept ----------------------------------------------------------------------------
def internal_columns(width: int, n: int, names: Sequence[str]) -> dict[str, slice]:
    """Columns of each logged internal in the loop's row buffer: n each, after the plant's ``width``."""
    return {name: slice(width + i * n, width + (i + 1) * n) for i, name in enumerate(names)}


class FullRecorder:
    """Every row of every simulation: XU (rows, B, width), the loop's row buffer each period (state,
    torque and what a realistic plant adds, see :class:`~jointlab.plant.chain.Layout`, then the
    controllers' internals), and ``extras``, the internals (rows, B, n) by name (views of XU)."""

    def __init__(self, rows: int, size: int, width: int, n: int, columns: Mapping[str, slice]):
        self.XU = np.empty((rows, size, width))  # one copy a period logs the whole row
        self.extras = {name: self.XU[:, :, cols] for name, cols in columns.items()}

    def block(self, start: int, length: int) -> np.ndarray:
        """The buffer for rows start..start+length−1: a view into the log."""
        return self.XU[start:start + length]

    def fold(self, start: int, stop: int, kept: np.ndarray) -> None:
        """Rows [start, stop) are final (nothing to do: they are already in the logs)."""

    def columns(self, layout: Layout, rows: slice, sim: int) -> dict[str, np.ndarray]:
        """Simulation ``sim``'s logs over ``rows`` by name: q, dq, u, and q_meas, dq_meas, u_cmd,
        q_motor, dq_motor, saturated where the layout has them (copies)."""
        n, row = layout.n, self.XU[rows, sim]
        out = {"q": row[:, :n].copy(), "dq": row[:, n:2 * n].copy(), "u": row[:, layout.segment("u")].copy()}
        for name, (a, b) in (("x_meas", ("q_meas", "dq_meas")), ("motor", ("q_motor", "dq_motor"))):
            seg = layout.segment(name)
            if seg is not None:
                block = row[:, seg]
                out[a], out[b] = block[:, :n].copy(), block[:, n:].copy()
        for name in ("u_cmd", "saturated"):
            seg = layout.segment(name)
            if seg is not None:
                out[name] = row[:, seg].copy() if name == "u_cmd" else row[:, seg] > 0.5
        return out


# --- the loop ---------------------------------------------------------------------------------
@dataclass
class _Group:
    """The simulations of a batch whose controllers share a class, with their stacked setup.

    ``law`` is the class's law, ``index`` a slice (the law's arrays are views of the row buffer)
    or an index array (a scattered group: its arrays are its own, gathered before and scattered
    after each call)."""

    cls: type
    params: LawParams
    index: Any
    ids: np.ndarray
    names: list[str]
    #: (columns in the row buffer, the law's (B, n) array) of each internal a scattered group logs
    scatter: list[tuple[slice, np.ndarray]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.law = self.cls.law  # whatever law the class has: its kernel's, or its own
        self.contiguous = isinstance(self.index, slice)


@dataclass
class LoopResult:
    """Per simulation: rows kept (all rows when complete), and why and how it stopped (or None)."""

    kept: np.ndarray
    failures: list[str | None]
    failure_kinds: list[str | None]


def _index(ids: list[int]) -> Any:
    """A slice (views, no copies) when the ids are consecutive, else the index array."""
    if ids == list(range(ids[0], ids[0] + len(ids))):
        return slice(ids[0], ids[0] + len(ids))
    return np.asarray(ids)


def make_groups(controllers: Sequence[Controller], refs: Sequence[Any], rows: int,
                layout: Layout | None = None) -> tuple[list[_Group], np.ndarray, dict[str, slice]]:
    """Group the controllers by class and stack each group's setups (refs: one, or one per controller).

    Returns the groups, the batch's row buffer ``xu`` (B, width) and the columns of the internals
    in it. A row holds the true state, the torque received and, with a realistic plant, the
    measured state, the command and the rotors (:class:`~jointlab.plant.chain.Layout`), then every
    internal the controllers log (NaN for a simulation whose controller has no such internal). The
    loop fills it every period and logs it in one copy; the laws read ``layout.law_x`` and write
    ``layout.law_u`` and their internals (views for a group of consecutive simulations).
    """
    size, n = len(controllers), controllers[0].n
    layout = layout or Layout(n)
    names = sorted({name for c in controllers for name in c.internal_names})
    columns = internal_columns(layout.width, n, names)
    xu = np.zeros((size, layout.width + n * len(names)))
    x, u = xu[:, layout.law_x], xu[:, layout.law_u]
    by_class: dict[type, list[int]] = {}
    for i, c in enumerate(controllers):
        by_class.setdefault(type(c), []).append(i)
    groups = []
    for cls, ids in by_class.items():
        members = [controllers[i] for i in ids]
        group_refs = refs if len(refs) == 1 else [refs[i] for i in ids]
        index = _index(ids)
        for name in names:
            if name not in cls.internal_names:
                xu[index, columns[name]] = np.nan
        views = isinstance(index, slice)
        internals = {name: xu[index, columns[name]] for name in cls.internal_names} if views else None
        params = stack_setups(members, group_refs, rows=rows, x=x[index] if views else None, u=u[index] if views else None,
                              internals=internals)
        scatter = [] if views else [(columns[name], params.internals[name]) for name in cls.internal_names]
        groups.append(_Group(cls, params, index, np.asarray(ids), [c.name for c in members], scatter))
    return groups, xu, columns


class _Loop:
    """The state of one :func:`run_closed_loop` call: the arrays each row reads and writes, which
    simulations still run, and what stopped the others."""

    def __init__(self, driver: Any, groups: list[_Group], xu: np.ndarray, chain: Chain, *, size: int, rows: int,
                 dt: float):
        self.driver, self.groups, self.xu, self.chain, self.dt = driver, groups, xu, chain, dt
        self.steps = rows - 1
        layout = chain.layout
        self.u_applied = xu[:, layout.segment("u")]
        self.x, self.u = xu[:, layout.law_x], xu[:, layout.law_u]  # what the laws read and write
        self.live = np.ones(size, dtype=bool)
        self.kept = np.full(size, rows, dtype=int)
        self.failures: list[str | None] = [None] * size
        self.kinds: list[str | None] = [None] * size
        self.pending: dict[int, tuple[int, str, str]] = {}  # controller errors of this block: sim -> (row, kind, why)
        self.ids: np.ndarray | None = None  # the simulations to step; None while all run
        self.unstepped = False  # whether the block ended at a failed row, before its step
        self.limited = layout.limits
        chain.bind(xu)
        for g in groups:  # where the drive limited the torque: a view, or the group's own copy
            g.params.saturated = chain.saturated[g.index] if g.contiguous else np.zeros_like(chain.saturated[g.index])

    # --- one row: measure, each group's law, actuate, log, write the torque -------------------------
    def row(self, k: int, logged: np.ndarray) -> None:
        """Row ``k``: the laws on what the sensors give, the torque the drives deliver, logged into
        ``logged`` (B, width) and written to the plants' ``ctrl`` (zero for a stopped simulation)."""
        self.chain.measure(self.driver.qpos, self.driver.qvel)
        for g in self.groups:
            self.law(g, k)
        saturating = self.chain.actuate()
        if self.limited:
            for g in self.groups:
                g.params.saturating = saturating
        logged[...] = self.xu
        ctrl = self.driver.ctrl
        ctrl[...] = self.u_applied
        if self.ids is not None:
            ctrl[~self.live] = 0.0

    def law(self, g: _Group, k: int) -> None:
        """Group ``g``'s law for row ``k``; what it raises ends only its own simulations."""
        p = g.params
        if not g.contiguous:
            np.take(self.x, g.index, axis=0, out=p.x)
            if self.limited:
                np.take(self.chain.saturated, g.index, axis=0, out=p.saturated)
        try:
            g.law(p, k, p.x, p.u)
        except CONTROLLER_ERRORS as exc:
            for i in g.ids[p.live]:
                self.pending.setdefault(int(i), (k, "controller_error", f"controller {g.names[0]} raised {type(exc).__name__}: {exc}"))
            p.u[...] = np.nan
        if p.errors:
            for local, msg in p.errors.items():
                self.pending.setdefault(int(g.ids[local]), (k, "controller_error", f"controller {g.names[local]} raised {msg}"))
            p.errors.clear()
        if not g.contiguous:
            self.u[g.index] = p.u
            for cols, value in g.scatter:
                self.xu[g.index, cols] = value

    def step(self, k: int) -> None:
        """Advance the running simulations one period from row ``k``; one MuJoCo refused is stopped."""
        driver = self.driver
        try:
            if self.ids is None:
                driver.step_all()
            else:
                driver.step(self.ids)
        except driver.StepError as exc:
            for i, msg in driver.errors_of(exc).items():
                if self.live[i]:
                    self.stop(i, k + 1, "diverged", f"MuJoCo raised: {msg}")
            self.refreeze()

    def block(self, logged: np.ndarray, start: int) -> int:
        """Rows from ``start`` into ``logged`` (m, B, width), each stepped but the last of the run;
        returns the rows done (fewer when a controller failed: the block ends at its row, not
        stepped yet, and ``unstepped`` is set)."""
        for j in range(logged.shape[0]):
            k = start + j
            self.row(k, logged[j])
            if self.pending:
                self.unstepped = True
                return j + 1
            if k < self.steps:
                self.step(k)
        return logged.shape[0]

    # --- stops ---------------------------------------------------------------------------------
    def stop(self, i: int, k: int, kind: str, why: str) -> None:
        """Simulation ``i`` stops at row ``k``: rows from ``k`` on are not kept."""
        self.failures[i] = f"{why} {at_step(k, k * self.dt)}"
        self.kinds[i] = kind
        self.kept[i] = k
        self.live[i] = False

    def refreeze(self) -> None:
        """Zero the torque of the stopped simulations and step only the others from now on."""
        self.driver.ctrl[~self.live] = 0.0
        self.ids = np.flatnonzero(self.live).astype(np.int32)
        for g in self.groups:
            g.params.set_live(self.live[g.index])

    def names(self) -> dict[int, str]:
        return {int(i): g.names[local] for g in self.groups for local, i in enumerate(g.ids)}


def run_closed_loop(driver: Any, groups: list[_Group], xu: np.ndarray, recorder: Any, *, size: int,
                    n: int, rows: int, dt: float, max_speed: float, chain: Chain) -> LoopResult:
    """Run every group's law on the driver's plants for ``rows`` rows, recording into ``recorder``.

    ``xu`` (B, width) is the row buffer of :func:`make_groups`, copied into the recorder's row each
    period. Each row (:meth:`_Loop.row`): :meth:`Chain.measure` gives the laws the sensors' reading
    of the plants' state (the exact state on the ideal plant), each group's law computes its
    command, :meth:`Chain.actuate` turns it into the torque the plants receive, the row is logged,
    the torque written to ``ctrl`` and the plants stepped one period (not after the last row).
    Never raises on a failed simulation: it is stopped at its first bad row (:func:`_check_block`),
    frozen, and reported in the result, while the others go on.

    The rows run in blocks of :data:`CHECK_EVERY`; each block is checked at its end, or at the row
    where a controller failed.
    """
    loop = _Loop(driver, groups, xu, chain, size=size, rows=rows, dt=dt)
    segments = (chain.layout.segment("x"), chain.layout.law_u)
    start = 0
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        while start < rows:
            logged = recorder.block(start, min(CHECK_EVERY, rows - start))
            done = loop.block(logged, start)
            k = start + done - 1
            if _check_block(loop, logged[:done], start, n, max_speed, segments):
                loop.refreeze()
            recorder.fold(start, k + 1, loop.kept)
            if not loop.live.any():
                break
            if loop.unstepped and k < loop.steps:  # a controller failed: the others step past its row
                loop.unstepped = False
                loop.step(k)
            start = k + 1
    return LoopResult(loop.kept, loop.failures, loop.kinds)


def _check_block(loop: _Loop, logged: np.ndarray, start: int, n: int, max_speed: float,
                 segments: tuple[slice, slice]) -> bool:
    """The one bad-row rule: stop the simulations with a bad row in ``logged`` (the rows of this
    block from ``start``) at their first one; True if any stopped.

    Bad rows: a state not finite or faster than ``max_speed`` ("diverged"), a controller that
    raised ("controller_error"), a torque not finite ("nonfinite_torque") or beyond what MuJoCo
    accepts ("mujoco_badctrl": MuJoCo would have zeroed it), and any other MuJoCo warning the
    driver reports for a simulation (at the block's first row: MuJoCo reset its state somewhere in
    the block).
    """
    X, U = logged[:, :, segments[0]], logged[:, :, segments[1]]
    alarms, pending = loop.driver.alarms(loop.live), loop.pending
    if not pending and not alarms:  # the common case, in a few calls: every row fine (NaN fails each test)
        if (np.abs(X[:, :, n:]).max() <= max_speed and np.abs(U).max() <= MUJOCO_MAX_CONTROL
                and math.isfinite(X.sum()) and math.isfinite(U.sum())):
            return False
    bad_x = ~np.isfinite(X).all(axis=2) | (np.abs(X[:, :, n:]) > max_speed).any(axis=2)  # (m, B)
    finite_u = np.isfinite(U).all(axis=2)
    huge_u = finite_u & (np.abs(U) > MUJOCO_MAX_CONTROL).any(axis=2)
    bad_u = ~finite_u | huge_u
    events: dict[int, tuple[int, int, str, str | None]] = {}  # sim -> (row, order, kind, why)
    for i in np.flatnonzero(loop.live & (bad_x.any(axis=0) | bad_u.any(axis=0))):
        rx, ru = np.flatnonzero(bad_x[:, i]), np.flatnonzero(bad_u[:, i])
        found = []
        if rx.size:
            found.append((start + int(rx[0]), 0, "diverged", diverged_reason(max_speed)))
        if ru.size:
            found.append((start + int(ru[0]), 2, "mujoco_badctrl" if huge_u[ru[0], i] else "nonfinite_torque", None))
        events[int(i)] = min(found, key=lambda ev: ev[:2])
    for i, (row, kind, why) in pending.items():
        if loop.live[i] and (i not in events or (row, 1) < events[i][:2]):
            events[i] = (row, 1, kind, why)
    pending.clear()
    names = loop.names()
    for i, (row, _, kind, why) in sorted(events.items()):
        if kind == "nonfinite_torque":
            why = f"controller {names[i]} returned a non-finite torque"
        elif kind == "mujoco_badctrl":
            why = (f"controller {names[i]} commanded a torque beyond MuJoCo's bound (|u| > {MUJOCO_MAX_CONTROL:g} N·m), "
                   "which MuJoCo zeroes (mjWARN_BADCTRL)")
        loop.stop(i, row, kind, why)
    warned = False
    k = start + X.shape[0] - 1
    for i, fired in sorted(alarms.items()):
        if i in events:  # a located bad control explains mjWARN_BADCTRL
            fired = [a for a in fired if a != "mjWARN_BADCTRL"]
        if fired and loop.live[i]:
            warned = True
            loop.stop(i, start, warning_kind(fired[0]),
                      f"MuJoCo warned {', '.join(fired)} (between steps {start} and {k}: it zeroes a bad control "
                      "and resets the state after a bad position, velocity or acceleration)")
    return bool(events) or warned


# --- what the entry point checks and builds ----------------------------------------------------------
def check_duration(duration: Any) -> None:
    """A run's horizon [s]: a finite number > 0; ConfigError naming ``duration`` otherwise."""
    if not (isinstance(duration, (int, float)) and not isinstance(duration, bool) and math.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration: expected a time > 0 s, got {duration!r}")


@contextlib.contextmanager
def mujoco_warnings_to_the_run() -> Iterator[None]:
    """Within the block MuJoCo's warnings are not printed: the loop reads its warning counters and
    ends the run with the warning named (``failure_kind``), so the message is in the run's record
    instead of loose on stderr. The previous handler (the user's, or MuJoCo's printing) is restored."""
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(_ignore)
    try:
        yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _ignore(message: str) -> None:
    """A MuJoCo warning handler that drops the message (its counters still count)."""


def plant_chain(plant: Plant, size: int, noise_keys: Sequence[int | None] | None = None) -> Chain:
    """The sensors and actuators of ``plant`` for a batch of ``size``: what the laws measure and
    what the plant receives (on the ideal plant, the exact state and the torque as commanded);
    ``noise_keys`` are the simulations' sensor-noise keys (see :func:`check_noise_keys`)."""
    layout = Layout.of(plant.options, plant.n)
    gear = np.asarray(plant.model.actuator_gear[:, 0], dtype=float)
    return Chain(plant.options, layout, gear, plant.control_period, size, plant.link_adr, plant.rotor_adr, noise_keys)


def check_noise_keys(value: Any, size: int, where: str = "noise_keys") -> list[int | None] | None:
    """Per simulation, the key its sensor noise is drawn with, beside the plant's ``seed``: None
    (the seed alone, for all) or ``size`` whole numbers >= 0 or None, e.g. each member's mismatch
    draw seed, so that Monte Carlo draws read different noise and a member reads what its single
    run with the same key reads. ConfigError naming ``where`` otherwise."""
    if value is None:
        return None
    keys = list(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    if keys is None or len(keys) != size:
        raise ConfigError(f"{where}: expected {size} keys (one per simulation) or None, got {value!r}")
    return [check_noise_key(key, f"{where}[{i}]") for i, key in enumerate(keys)]


def check_noise_key(key: Any, where: str = "noise_key") -> int | None:
    """One simulation's noise key: None or a whole number >= 0; ConfigError naming ``where`` otherwise."""
    if key is not None and (isinstance(key, bool) or not isinstance(key, (int, np.integer)) or key < 0):
        raise ConfigError(f"{where}: expected a whole number >= 0 or None, got {key!r}")
    return None if key is None else int(key)

"""What :func:`jointlab.sim.simulate` returns: :class:`Runs`, one result with a batch axis, for one
run and for many.

``Runs`` holds the logs time-major, (rows, nsim, n); ``runs[i]`` (or ``runs.trajectory(i)``) is
member i as a :class:`~jointlab.sim.loop.Trajectory`, cut at its stop, and ``runs.summaries()``
one :class:`RunSummary` per member (its :class:`~jointlab.sim.metrics.RunMetrics`, peak motor
speed and stop). A run made with ``keep="summaries"`` holds the streamed summaries only (memory
O(nsim·n) whatever the horizon); asking it for a member's rows is a one-line ConfigError.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from jointlab.errors import ConfigError
from jointlab.sim.loop import Trajectory
from jointlab.sim.metrics import RunMetrics, run_metrics

#: What :func:`jointlab.sim.simulate` keeps of each run: every row, or the running sums only.
KEEP = ("trajectories", "summaries")

#: The columns a realistic plant adds to a member's :class:`~jointlab.sim.loop.Trajectory`.
REALISM_COLUMNS = ("q_meas", "dq_meas", "u_cmd", "q_motor", "dq_motor", "saturated")


@dataclass(frozen=True)
class RunSummary:
    """One member's summary.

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

    @classmethod
    def of(cls, metrics: RunMetrics, speed: float, failure: str | None, kept: int, t: np.ndarray) -> "RunSummary":
        """The summary of a member that kept ``kept`` rows of the times ``t`` [s]."""
        if failure is None:
            return cls(metrics, speed, None, -1, float("nan"))
        return cls(metrics, speed, failure, int(kept), float(t[kept]))


@dataclass
class Runs:
    """The runs of one :func:`jointlab.sim.simulate` call, a batch axis first: arrays are
    (rows, nsim, n) [SI units]; a single run is a batch of one.

    Attributes:
        t: time [s], (rows,).
        gear: the plant's gear ratio per member and actuator, (nsim, n).
        kept: rows kept per member (all rows when complete), (nsim,).
        failures: per member, why it stopped early (with step and time), or None.
        failure_kinds: per member, the class of the stop (as ``Trajectory.failure_kind``).
        internal_names: per member, the internals its controller logs.
        keep: ``"trajectories"`` (every row kept) or ``"summaries"`` (running sums only: the
            arrays below are None and ``runs[i]`` is refused).
        q, dq: joint positions [rad] and velocities [rad/s], (rows, nsim, n).
        qd, dqd: reference positions and velocities, (rows, nsim, n) or (rows, 1, n) when shared.
        u: motor torque tau_m [N·m], (rows, nsim, n).
        extras: controller internals by name, (rows, nsim, n); NaN for members without it.
        logs, layout: the loop's full rows and their columns (what a realistic plant adds).
        streamed: with ``keep="summaries"``, the members' summaries.
    """

    t: np.ndarray
    gear: np.ndarray
    kept: np.ndarray
    failures: list[str | None]
    failure_kinds: list[str | None]
    internal_names: list[tuple[str, ...]]
    keep: str = "trajectories"
    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    qd: np.ndarray | None = None
    dqd: np.ndarray | None = None
    u: np.ndarray | None = None
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    logs: Any = None
    layout: Any = None
    streamed: list[RunSummary] | None = None

    @property
    def nsim(self) -> int:
        return len(self.failures)

    def __len__(self) -> int:
        return self.nsim

    @property
    def complete(self) -> np.ndarray:
        """(nsim,) bool: which members reached the end."""
        return np.array([f is None for f in self.failures], dtype=bool)

    def __getitem__(self, i: int) -> Trajectory:
        return self.trajectory(i)

    def __iter__(self) -> Iterator[Trajectory]:
        return (self.trajectory(i) for i in range(self.nsim))

    def trajectory(self, i: int) -> Trajectory:
        """Member ``i`` as a Trajectory, rows up to its stop (copies). ConfigError when the run
        kept summaries only; IndexError when there is no member ``i``."""
        if self.keep != "trajectories":
            raise ConfigError(f"runs[{i}]: these runs kept summaries only (keep={self.keep!r}): "
                              "simulate with keep='trajectories' for a member's rows")
        i = self._index(i)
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

    def _index(self, i: Any) -> int:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"runs[{i!r}]: expected a whole number (a member's index), got {type(i).__name__}")
        if not -self.nsim <= i < self.nsim:
            raise IndexError(f"runs[{i}]: expected a member index in [0, {self.nsim}), these runs have {self.nsim}")
        return int(i) % self.nsim

    def _realism(self, i: int, k: int) -> dict[str, Any]:
        if self.logs is None or self.layout is None or self.layout.ideal:  # limits imply a command column
            return {}
        cols = self.logs.columns(self.layout, slice(0, k), i)
        return {name: cols.get(name) for name in REALISM_COLUMNS}

    def summaries(self) -> list[RunSummary]:
        """Per-member summaries: streamed (``keep="summaries"``), or from the full trajectories
        (:func:`~jointlab.sim.metrics.run_metrics`): the same figures up to summation order."""
        if self.streamed is not None:
            return list(self.streamed)
        out = []
        for i in range(self.nsim):
            traj = self.trajectory(i)
            speed = float(np.max(np.abs(traj.dq) * self.gear[i])) if traj.t.size else float("nan")
            out.append(RunSummary.of(run_metrics(traj), speed, self.failures[i], traj.t.size, self.t))
        return out

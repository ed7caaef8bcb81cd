"""A run's own integration error, measured from its log.

The plant integrates each control period in ``substeps`` MuJoCo steps. How far that is from the
exact motion is measured here on the run itself: a sample of its periods (the first
:data:`FIRST_PERIODS`, then every :data:`EVERY`-th, at most :data:`MAX_SPREAD` of those: a
longer run's are spread evenly over it) is integrated again from the logged state with
the logged torque, at ``refine`` times the substeps, and the state it reaches is compared with the
next logged state. For a method of order p (RK4: p = 4) the refined step's own error is
``refine**-p`` of the plant's, so the difference is ``1 − refine**-p`` of the plant's one-period
error: 99.6 % of it for RK4 and 75 % for Euler at refine = 4. At refine = 1 the re-integration
repeats the plant's own steps and the difference is zero (a test holds it there).

What is re-integrated is the plant alone: the state MuJoCo integrates (the links and, with elastic
drives, the rotors) and the torque it received in that period (after delay and limits). Sensors
and the law play no part: the error measured is the physics step's, not the controller's.
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

from jointlab import checks

#: The first periods re-integrated (the largest accelerations are at the start of a step response).
FIRST_PERIODS = 20
#: Then every EVERY-th period.
EVERY = 50
#: At most this many periods after the first ones: beyond MAX_SPREAD * EVERY periods (25 s at 1 ms)
#: the sampled periods are spread evenly over the run, so that the check costs a bounded time
#: (about 40 µs a period re-integrated) whatever the run's length.
MAX_SPREAD = 500
#: Substeps of the re-integration, as a multiple of the plant's.
REFINE = 4


@dataclass(frozen=True)
class IntegrationError:
    """The measured one-period integration error of a run.

    Attributes:
        periods: how many periods were re-integrated.
        refine: the re-integration's substeps, as a multiple of the plant's (>= 1).
        worst_q, median_q: largest and median |Δq| over the sampled periods and joints [rad].
        worst_dq, median_dq: the same for q̇ [rad/s].
        worst_period: the period (row index k, from row k to k + 1) of the largest |Δq|.

    No wall time is recorded: a run's files are the same bytes in every process.
    """

    periods: int
    refine: int
    worst_q: float
    median_q: float
    worst_dq: float
    median_dq: float
    worst_period: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def sampled_periods(rows: int, *, first: int = FIRST_PERIODS, every: int = EVERY,
                    spread: int = MAX_SPREAD) -> np.ndarray:
    """Row indices k whose period [t_k, t_k+1) is re-integrated: 0..first−1, then every
    ``every``-th, all with a logged next row (k + 1 < rows); when that gives more than ``spread``,
    ``spread`` periods evenly spaced from 0 to the last instead (the last period included)."""
    steps = max(rows - 1, 0)
    stride = np.arange(0, steps, max(every, 1))
    if stride.size > spread:
        stride = np.unique(np.linspace(0, steps - 1, max(spread, 1)).round().astype(int))
    ks = np.union1d(np.arange(min(first, steps)), stride)
    return ks.astype(int)


def integration_error(plant: Any, traj: Any, *, refine: int = REFINE, first: int = FIRST_PERIODS,
                      every: int = EVERY) -> IntegrationError | None:
    """The one-period integration error of ``traj``, a run of ``plant``
    (:class:`~jointlab.plant.mujoco_plant.Plant`, :class:`~jointlab.sim.loop.Trajectory`).

    None when the run has fewer than two rows or its logged rows are not finite (a diverged run's
    last rows): there is then no period to re-integrate.
    """
    refine = checks.whole("refine", refine, lo=1, expected="an integer >= 1")
    rows = traj.t.shape[0]
    ks = sampled_periods(rows, first=first, every=every)
    finite = np.isfinite(traj.q).all(axis=1) & np.isfinite(traj.dq).all(axis=1) & np.isfinite(traj.u).all(axis=1)
    ks = ks[finite[ks] & finite[ks + 1]] if ks.size else ks
    if ks.size == 0:
        return None
    model = copy.copy(plant.model)  # a copy: the plant's own model keeps its timestep
    model.opt.timestep = plant.model.opt.timestep / refine
    data = mujoco.MjData(model)
    nsteps = plant.substeps * refine
    link, rotor = plant.link_adr, plant.rotor_adr
    elastic = rotor is not None and traj.q_motor is not None
    dq_err = np.empty((ks.size, traj.n))
    q_err = np.empty((ks.size, traj.n))
    for j, k in enumerate(ks):
        qpos, qvel = plant.full_state(traj.q[k], traj.dq[k])
        if elastic:
            qpos[rotor], qvel[rotor] = traj.q_motor[k], traj.dq_motor[k]
        mujoco.mj_resetData(model, data)
        data.qpos[:], data.qvel[:] = qpos, qvel
        data.ctrl[:] = traj.u[k]
        mujoco.mj_step(model, data, nsteps)
        q_err[j] = np.abs(data.qpos[link] - traj.q[k + 1])
        dq_err[j] = np.abs(data.qvel[link] - traj.dq[k + 1])
    per_q = q_err.max(axis=1)
    return IntegrationError(
        periods=int(ks.size), refine=refine,
        worst_q=float(per_q.max()), median_q=float(np.median(q_err)),
        worst_dq=float(dq_err.max()), median_dq=float(np.median(dq_err)),
        worst_period=int(ks[int(np.argmax(per_q))]),
    )

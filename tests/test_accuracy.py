"""A run's own integration error (jointlab.plant.accuracy): re-integration from the log."""

from __future__ import annotations

import numpy as np
import pytest

from jointlab.arm.params import ArmParams
from jointlab.control import make_controller
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.plant.accuracy import integration_error, sampled_periods
from jointlab.plant.mujoco_plant import Plant
from jointlab.plant.options import CONVERGENCE_BOUND, PlantOptions
from jointlab.sim import simulate
from jointlab.sim.references import Constant

GOAL = (np.pi / 2, -np.pi / 2)
FBL = {"kp": 22500.0, "kd": 300.0}


def _run(options: PlantOptions, duration: float = 0.3, controller: str = "fbl", gains=None):
    arm = ArmParams()
    plant = Plant.from_params(arm, options=options)
    ctrl = make_controller(controller, FBL if gains is None else gains, ControllerModel.from_params(arm),
                           dt=plant.control_period)
    traj = simulate(plant, ctrl, Constant(GOAL), duration=duration, q0=np.zeros(2))[0]
    assert traj.complete
    return plant, traj


def test_sampled_periods_first_then_every_fiftieth():
    ks = sampled_periods(301)
    assert list(ks[:20]) == list(range(20))
    assert set(range(0, 300, 50)) <= set(ks)
    assert ks.max() < 300 and len(ks) == len(set(ks))


@pytest.mark.parametrize("options", [
    PlantOptions(),
    PlantOptions(integrator="Euler", substeps=1),
    PlantOptions(joint_stiffness=(3.0e4,), joint_damping=(5.0,)),
    PlantOptions(delay_periods=2),
], ids=["rk4x2", "euler", "elastic", "delay"])
def test_refine_one_repeats_the_plants_own_steps(options):
    """At refine = 1 the re-integration is the plant's own step from the logged state and torque:
    it must land on the logged next state (rotors included), or the state or torque is misread."""
    gains = {"kp": 500.0, "kd": 100.0} if options.joint_stiffness else None
    plant, traj = _run(options, controller="pd" if gains else "fbl", gains=gains)
    err = integration_error(plant, traj, refine=1)
    assert err.worst_q <= 1e-12 and err.worst_dq <= 1e-9


def test_default_plant_is_within_the_convergence_bound_and_euler_is_not():
    plant, traj = _run(PlantOptions())
    rk4 = integration_error(plant, traj)
    assert rk4.worst_q < CONVERGENCE_BOUND
    plant_e, traj_e = _run(PlantOptions(integrator="Euler", substeps=1))
    euler = integration_error(plant_e, traj_e)
    assert euler.worst_q > 100 * rk4.worst_q
    assert plant.model.opt.timestep == pytest.approx(plant.control_period / plant.substeps)  # untouched


def test_estimate_is_the_first_order_fraction_of_the_true_error_for_euler():
    """Euler (order 1): the refine-4 difference is 1 − 1/4 of the one-period error; the true error
    is taken from a 256× finer re-integration (99.6 % of it)."""
    plant, traj = _run(PlantOptions(integrator="Euler", substeps=1))
    coarse = integration_error(plant, traj, refine=4)
    fine = integration_error(plant, traj, refine=256)
    assert coarse.worst_q / fine.worst_q == pytest.approx(0.75, abs=0.06)


def test_rk4_estimate_is_converged_in_refine():
    """RK4 (order 4): refine 4 already gives 99.6 % of the error that refine 32 gives."""
    plant, traj = _run(PlantOptions(integrator="RK4", substeps=1))
    a, b = integration_error(plant, traj, refine=4), integration_error(plant, traj, refine=32)
    assert a.worst_q == pytest.approx(b.worst_q, rel=0.02)


def test_bad_refine_and_short_runs():
    plant, traj = _run(PlantOptions(), duration=0.002)
    for bad in (0, 1.5, True):
        with pytest.raises(ValueError, match="refine"):
            integration_error(plant, traj, refine=bad)
    one_row = type(traj)(**{**traj.__dict__, "t": traj.t[:1], "q": traj.q[:1], "dq": traj.dq[:1],
                            "qd": traj.qd[:1], "dqd": traj.dqd[:1], "u": traj.u[:1], "tau": traj.tau[:1]})
    assert integration_error(plant, one_row) is None


def test_sampled_periods_of_a_long_run_are_bounded_and_spread():
    """A run longer than MAX_SPREAD * EVERY periods is sampled at MAX_SPREAD evenly spaced periods
    (and its first ones): the check's cost stops growing with the run's length, and the samples
    still reach its last period."""
    from jointlab.plant.accuracy import EVERY, FIRST_PERIODS, MAX_SPREAD

    short = sampled_periods(MAX_SPREAD * EVERY + 1)  # exactly MAX_SPREAD strided samples: unchanged rule
    assert set(range(0, MAX_SPREAD * EVERY, EVERY)) <= set(short)
    for rows in (MAX_SPREAD * EVERY + 2, 40_501, 1_000_001):
        ks = sampled_periods(rows)
        assert list(ks[:FIRST_PERIODS]) == list(range(FIRST_PERIODS))
        assert len(ks) <= FIRST_PERIODS + MAX_SPREAD and len(ks) == len(set(ks))
        assert ks.max() == rows - 2  # the last period, from the second-to-last row to the last
        gaps = np.diff(ks[ks >= FIRST_PERIODS])
        assert gaps.max() - gaps.min() <= 1  # evenly spread

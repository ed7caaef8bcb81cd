"""The benchmark's peers compute the same physics as jointlab's plant (jointlab.bench.peer).

These tests time nothing: they check that Drake's continuous ``MultibodyPlant`` (parsed from the
URDF jointlab writes, with rotor inertia and joint damping) under the same 1 ms zero-order-hold law
follows MuJoCo's trajectory, for pd_g regulation and fbl tracking, and that a deliberately wrong
plant (no rotor inertia) does not -- so the agreement test can fail.

The bound: MuJoCo's default integration (RK4 × 2 substeps per 1 ms) is held within
``CONVERGENCE_BOUND`` = 1e-6 rad of a converged integration on every shipped experiment, and Drake
at error-controlled accuracy 1e-8 is converged far below that, so the two must agree within 1e-6
rad (measured: ~3e-10 rad on both tasks). Leaving the reflected rotor inertia out of Drake's plant
moves the trajectories by ~1e-2 rad (pd_g) and ~3e-3 rad (fbl), more than 100 times the benchmark's
agreement bound.

The Drake and rtb tests are skipped when ``pydrake`` or ``roboticstoolbox`` is not installed: they
come with the ``peer`` extra (``pip install -e '.[peer]'``, which ``make bench`` installs), while
``make test`` installs only ``.[test]``, so there these tests are skipped. The target-row tests
need neither.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from jointlab.arm.params import ArmParams
from jointlab.bench import peer
from jointlab.plant.mujoco_plant import Plant
from jointlab.plant.options import CONVERGENCE_BOUND

STATE = (np.array([0.3, -0.2]), np.array([0.1, 0.4]))
TORQUE = np.array([1.0, 2.0])  # joint side [N·m]


def mujoco_acceleration(params: ArmParams) -> np.ndarray:
    plant = Plant.from_params(params)
    plant.set_state(*STATE)
    plant.data.ctrl[:] = TORQUE / np.asarray(params.gear_ratios)  # ctrl is the motor torque
    mujoco.mj_forward(plant.model, plant.data)
    return plant.data.qacc.copy()


@pytest.fixture(scope="module")
def drake():
    return pytest.importorskip("pydrake")


@pytest.fixture(scope="module")
def mujoco_runs():
    return {task: peer.jointlab_runner(task)() for task in peer.TASKS}


def test_drake_forward_dynamics_equal_mujoco(drake):
    """Same M(q) (reflected inertia on its diagonal) and the same q̈ for the same joint torque."""
    params = ArmParams()
    plant = peer.drake_plant(peer.arm_urdf(params), gravity=params.gravity)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, STATE[0])
    plant.SetVelocities(context, STATE[1])
    plant.get_actuation_input_port().FixValue(context, TORQUE)
    mj = Plant.from_params(params)
    mj.set_state(*STATE)
    np.testing.assert_allclose(plant.CalcMassMatrix(context), mj.mass_matrix(), rtol=1e-12, atol=1e-12)
    derivatives = plant.AllocateTimeDerivatives()
    plant.CalcTimeDerivatives(context, derivatives)
    np.testing.assert_allclose(derivatives.CopyToVector()[2:], mujoco_acceleration(params), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("task", peer.TASKS)
def test_drake_trajectory_agrees_with_mujoco(drake, mujoco_runs, task):
    ours = mujoco_runs[task]
    run = peer.DrakeTask(task).run()
    assert ours.complete
    assert run.t.shape == ours.t.shape and np.allclose(run.t, ours.t, atol=1e-12)
    dq = peer.max_abs_dq(run.t, run.q, ours.t, ours.q)
    assert dq <= CONVERGENCE_BOUND, f"{task}: MuJoCo and Drake differ by {dq:.3g} rad"


@pytest.mark.parametrize("task", peer.TASKS)
def test_drake_without_rotor_inertia_disagrees(drake, mujoco_runs, task):
    ours = mujoco_runs[task]
    run = peer.DrakeTask(task, rotor_inertia=False).run()
    dq = peer.max_abs_dq(run.t, run.q, ours.t, ours.q)
    assert dq > 100 * peer.AGREEMENT_BOUND, f"{task}: a plant without rotor inertia differs by only {dq:.3g} rad"


def test_rtb_arm_forward_dynamics_equal_mujoco():
    pytest.importorskip("roboticstoolbox")
    params = ArmParams()
    robot = peer._rtb_arm(params)
    np.testing.assert_allclose(robot.accel(*STATE, TORQUE), mujoco_acceleration(params), rtol=1e-10, atol=1e-10)
    mj = Plant.from_params(params)
    mj.set_state(*STATE)
    np.testing.assert_allclose(robot.gravload(STATE[0]), mj.gravity(), rtol=1e-10, atol=1e-10)


# --- the target rows (no peer needed) ----------------------------------------------------------
def _task(ratio: float, dq: float) -> dict:
    return {"repeats": 2, "jointlab_s": 0.05, "drake_s": 0.05 * ratio, "drake_ratio": ratio,
            "drake_max_abs_dq_rad": dq, "drake_steps": 10, "drake_derivative_evaluations": 30}


def test_row_met_when_faster_and_agreeing():
    row = peer._row("peer.drake.pd_g", _task(2.5, 3e-10), "drake", judged=True)
    assert row.met and row.value == 2.5 and row.sense == ">=" and row.limit == 1.0
    assert row.measured["max_abs_dq_rad"] == 3e-10 and row.measured["dq_bound_rad"] == peer.AGREEMENT_BOUND


def test_row_missed_when_engines_disagree():
    row = peer._row("peer.drake.fbl", _task(2.5, 1e-3), "drake", judged=True)
    assert not row.met and math.isnan(row.value)
    assert row.measured["time_ratio"] == 2.5 and "disagree" in row.profile


def test_row_missed_when_slower():
    row = peer._row("peer.drake.fbl", _task(0.5, 3e-10), "drake", judged=True)
    assert not row.met and row.value == 0.5 and row.profile


def test_rows_when_peers_are_not_installed(monkeypatch):
    monkeypatch.setattr(peer, "installed", lambda module: False)
    rows, details = peer.peer_targets(quick=True)
    assert [r.id for r in rows] == ["peer.rtb.pd_g", "peer.drake.pd_g", "peer.drake.fbl"]
    for row in rows:
        assert not row.met and math.isnan(row.value) and "not installed" in row.note
        assert row.to_dict()["value"] is None
    assert details["tasks"] == {}

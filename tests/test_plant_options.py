"""The [plant] table: control period and physics substeps apart, the exact plant kept, MuJoCo's
own alarms read."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from jointlab.arm.mjcf import compiled_numbers
from jointlab.arm.params import ArmParams
from jointlab.control import make_controller
from jointlab.control.base import Controller
from jointlab.control.open_loop import NoGains
from jointlab.errors import ConfigError
from jointlab.experiments.files import parse_experiment
from jointlab.experiments.runner import run_and_write
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.plant.mujoco_plant import Plant
from jointlab.plant.options import PlantOptions
from jointlab.sim import simulate
from jointlab.sim.references import Constant


def test_defaults_and_physics_step():
    opts = PlantOptions(control_period=2e-3, integrator="RK4", substeps=4)
    assert opts.physics_step == pytest.approx(5e-4)
    plant = Plant.from_params(ArmParams(), options=opts)
    assert plant.model.opt.timestep == pytest.approx(5e-4)
    assert plant.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert plant.control_period == 2e-3 and plant.substeps == 4


@pytest.mark.parametrize("table, match", [
    ({"integrator": "rk4"}, r"plant\.integrator: expected one of Euler, implicit, implicitfast, RK4, got 'rk4'"),
    ({"substeps": 0}, r"plant\.substeps: expected a whole number from 1"),
    ({"substeps": 2.0}, r"plant\.substeps: expected a whole number"),
    ({"substeps": True}, r"plant\.substeps"),
    ({"control_period": -1e-3}, r"plant\.control_period: expected a period in"),
    ({"control_period": float("nan")}, r"plant\.control_period"),
    ({"timestep": 1e-3}, r"plant\.timestep: unknown key; expected one of: control_period, integrator, substeps"),
])
def test_bad_plant_tables_name_the_key(table, match):
    with pytest.raises(ConfigError, match=match):
        PlantOptions.from_mapping(table)


def test_a_control_period_is_substeps_physics_steps_with_the_torque_held(model):
    """One period of 1 ms in 10 RK4 substeps equals 10 mj_steps of 0.1 ms with the same ctrl."""
    arm = ArmParams()
    plant = Plant.from_params(arm, options=PlantOptions(integrator="RK4", substeps=10))
    ctrl = make_controller("pd", None, ControllerModel.from_params(arm), dt=plant.control_period)
    tr = simulate(plant, ctrl, Constant((0.5, -0.5)), duration=0.05, q0=np.zeros(2))[0]
    assert tr.t[1] - tr.t[0] == pytest.approx(1e-3)
    fresh = Plant.from_params(arm, options=PlantOptions(integrator="RK4", substeps=10))
    fresh.reset(np.zeros(2))
    for k in range(tr.t.size - 1):
        fresh.data.ctrl[:] = tr.u[k]
        for _ in range(10):
            mujoco.mj_step(fresh.model, fresh.data)
        np.testing.assert_array_equal(fresh.data.qpos, tr.q[k + 1])


def test_finer_integration_converges_to_the_same_motion():
    """Free fall from the horizontal: RK4 at 1 ms and at 0.1 ms agree to O(h⁴); Euler at 1 ms does not."""
    arm = ArmParams()
    runs = {}
    for label, opts in {"rk4": PlantOptions(integrator="RK4"), "rk4_fine": PlantOptions(integrator="RK4", substeps=10),
                        "euler": PlantOptions(integrator="Euler")}.items():
        plant = Plant.from_params(arm, options=opts)
        zero = make_controller("zero", None, ControllerModel.from_params(arm), dt=plant.control_period)
        runs[label] = simulate(plant, zero, Constant((0.0, 0.0)), duration=1.0, q0=np.zeros(2))[0].q
    assert np.abs(runs["rk4"] - runs["rk4_fine"]).max() < 1e-6
    assert np.abs(runs["euler"] - runs["rk4_fine"]).max() > 1e-3


def test_a_run_folder_keeps_the_exact_plant_and_its_options(tmp_path):
    exp = parse_experiment({
        "name": "held", "duration": 0.05, "reference": {"kind": "constant", "q": [0.1, 0.1]},
        "controllers": [{"type": "pd"}], "plant": {"integrator": "RK4", "substeps": 2},
    })
    run_and_write(exp, tmp_path, echo=lambda s: None)
    folder = tmp_path / "held"
    kept = mujoco.MjModel.from_xml_path(str(folder / "plant.xml"))
    used = Plant.from_params(ArmParams(), options=exp.plant).model
    assert compiled_numbers(kept) == compiled_numbers(used)
    assert kept.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4 and kept.opt.timestep == pytest.approx(5e-4)
    meta = json.loads((folder / "pd.json").read_text())
    assert {k: meta["plant"][k] for k in ("control_period", "integrator", "substeps", "physics_step")} == {
        "control_period": 1e-3, "integrator": "RK4", "substeps": 2, "physics_step": 5e-4}
    assert meta["plant"]["torque_limit"] is None and meta["plant"]["delay_periods"] == 0  # the ideal plant


class Huge(Controller):
    """Asks for a motor torque MuJoCo refuses (beyond its 1e10 bound) from t = 20 ms."""

    name = "huge"
    gains_type = NoGains

    @staticmethod
    def law(p, k, x, out):
        out[:] = 1e11 if p.t[k] >= 0.02 else 0.0


def test_a_control_mujoco_rejects_stops_the_run_with_the_warning_named(plant, model):
    tr = simulate(plant, Huge(NoGains(), model, dt=1e-3), Constant((0.0, 0.0)), duration=0.2, q0=np.zeros(2))[0]
    assert not tr.complete and tr.failure_kind == "mujoco_badctrl"
    assert "mjWARN_BADCTRL" in tr.failure and "at step 20, t = 0.020 s" in tr.failure
    assert tr.t.size == 20 and np.abs(tr.u).max() == 0.0  # the rows kept are the ones the plant received


def test_the_batch_stops_a_rejected_control_the_same_way(plant, model):
    ok = make_controller("pd", None, model, dt=1e-3)
    res = simulate(plant, [ok, Huge(NoGains(), model, dt=1e-3)], Constant((0.0, 0.0)), duration=0.2, q0=np.zeros(2))
    assert res.failure_kinds == [None, "mujoco_badctrl"] and res.kept.tolist() == [201, 20]


def test_a_state_mujoco_resets_is_not_a_complete_run(plant, model):
    """MuJoCo resets a state whose velocity is beyond its bound; the run says so instead of going on."""
    zero = make_controller("zero", None, model, dt=1e-3)
    tr = simulate(plant, zero, Constant((0.0, 0.0)), duration=0.2, q0=np.zeros(2), dq0=np.array([1e11, 0.0]),
                  max_speed=float("inf"))[0]
    assert not tr.complete and tr.failure_kind.startswith("mujoco_bad")
    assert "mjWARN_BAD" in tr.failure


def test_mujocos_warning_is_in_the_runs_record_not_loose_on_stderr(plant, model, capfd):
    before = mujoco.get_mju_user_warning()
    tr = simulate(plant, Huge(NoGains(), model, dt=1e-3), Constant((0.0, 0.0)), duration=0.1, q0=np.zeros(2))[0]
    assert tr.failure_kind == "mujoco_badctrl"
    out, err = capfd.readouterr()
    assert "Nan, Inf or huge value" not in out + err
    assert mujoco.get_mju_user_warning() is before  # the caller's handler is back

"""LQR weights from a specification (jointlab.studies.tune, jointlab tune)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from jointlab.control import design
from jointlab.studies import tune
from jointlab.cli.main import main
from jointlab.control import make_controller
from jointlab.errors import ConfigError
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.arm.params import ArmParams
from jointlab.plant.mujoco_plant import Plant
from jointlab.sim.references import Constant
from jointlab.sim import simulate
from jointlab.cli.tune import load_tune, run_tune, status_of

REPO = Path(__file__).resolve().parents[1]
TUNE = REPO / "experiments" / "tune_lqr.toml"


@pytest.fixture(scope="module")
def tuned():
    cfg = load_tune(TUNE)
    result, check = run_tune(cfg)
    return cfg, result, check


@pytest.mark.filterwarnings("ignore::jointlab.control.design.SamplingWarning")
def test_closed_form_gain_matches_design_lqr_gains():
    arm = ArmParams()
    spec = load_tune(TUNE).spec
    lin = design.linear_model(arm)
    joints = tune._joint_models(lin, [lin], spec, 1e-3)
    for aq, av in ((1.0, 1.0), (0.01, 300.0), (50.0, 0.002)):
        Q, R = tune._weights(joints, np.log10([aq, av, aq, av]))
        K = np.asarray(design.lqr_gains(lin, Q, R).K)
        for i, j in enumerate(joints):
            np.testing.assert_allclose(tune._gain(j, aq, av)[0], K[i, [i, 2 + i]], rtol=1e-8)
        assert np.allclose(K[0, [1, 3]], 0) and np.allclose(K[1, [0, 2]], 0)  # decentralized


def test_linear_step_matches_a_plain_simulation_loop():
    arm = ArmParams()
    spec = load_tune(TUNE).spec
    lin = tune.pose_model(arm, spec.q_start)
    K = np.asarray(design.lqr_gains(design.linear_model(arm), [1.0, 1.0, 0.01, 0.01], 1e-3).K)
    fast = tune.linear_step(lin, K, spec, 1e-3, 1.0)
    ad, bd = lin.discretize(1e-3)
    kr = lin.gear_ratios
    x = np.concatenate([kr * spec.q_start, [0, 0]])
    xd = np.concatenate([kr * (np.asarray(spec.q_start) + spec.step), [0, 0]])
    qs, us = [], []
    for _ in range(1001):
        u = K @ (xd - x)
        qs.append(x[:2] / kr)
        us.append(u)
        x = ad @ x + bd @ u
    slow = tune.response_metrics(np.arange(1001) * 1e-3, np.array(qs), xd[:2] / kr, np.asarray(spec.step), spec.band, np.array(us))
    for name in ("settling_time", "overshoot", "peak_torque", "final_error"):
        np.testing.assert_allclose(getattr(fast, name), getattr(slow, name), rtol=1e-9, atol=1e-12)


def test_pose_model_matches_the_plant_mass_matrix():
    arm = ArmParams()
    plant = Plant.from_params(arm)
    q = np.array([0.3, -0.7])
    plant.set_state(q, np.zeros(2))
    lin = tune.pose_model(arm, q)
    kr = np.asarray(arm.gear_ratios)
    np.testing.assert_allclose(np.outer(kr, kr) * lin.M_m, plant.mass_matrix(), rtol=1e-10)


def test_tuned_lqr_meets_the_spec_it_reports_on_the_plant(tuned):
    cfg, result, check = tuned
    assert status_of(result, check) == "MET"
    spec = cfg.spec
    # rerun independently: the experiment-file gains, the nominal model, the MuJoCo plant
    arm = cfg.arm
    plant = Plant.from_params(arm)
    gains = {"Q": result.Q.tolist(), "R": result.R.tolist(), "disturbance_rejection": True}
    ctrl = make_controller("lqr", gains, ControllerModel.from_params(arm), dt=plant.control_period)
    goal = np.asarray(spec.q_start) + spec.step
    traj = simulate(plant, ctrl, Constant(tuple(goal)), duration=cfg.duration, q0=np.asarray(spec.q_start))[0]
    assert traj.complete
    err = traj.q - goal
    step = np.asarray(spec.step)
    for i in range(arm.n):
        overshoot = max(0.0, float(np.max(err[:, i] * np.sign(step[i])))) / abs(step[i])
        assert overshoot <= spec.overshoot
        late = traj.t >= spec.settling_time
        assert np.all(np.abs(err[late, i]) <= spec.band * abs(step[i]))
        feedback = traj.u[:, i] - traj.extras["d"][:, i]
        assert np.max(np.abs(feedback)) <= spec.peak_motor_torque[i]
    # the reported weights are Bryson's times the reported scales, within the search box
    assert np.all((result.scales >= cfg.options.scale_min) & (result.scales <= cfg.options.scale_max))


def test_infeasible_spec_is_reported_with_the_closest_and_exit_1(tmp_path, capsys):
    path = tmp_path / "t.toml"
    path.write_text(TUNE.read_text().replace("settling_time = 0.8 ", "settling_time = 0.1 "))
    assert main(["tune", str(path), "--out", str(tmp_path / "out")]) == 1
    assert "INFEASIBLE" in capsys.readouterr().out
    record = json.loads((tmp_path / "out" / "tune.json").read_text())
    assert record["status"] == "INFEASIBLE"
    assert max(record["ratio"]) > 1
    assert "INFEASIBLE" in (tmp_path / "out" / "tune.md").read_text()


def test_tune_cli_met_exit_0(tmp_path):
    assert main(["tune", str(TUNE), "--out", str(tmp_path / "out")]) == 0
    record = json.loads((tmp_path / "out" / "tune.json").read_text())
    assert record["status"] == "MET" and all(all(row) for row in record["plant_meets"])


@pytest.mark.parametrize(
    "old, new, match",
    [
        ("size = [0.2, 0.2]", "size = [0.2, 0.0]", r"step.size\[1\]"),
        ("overshoot = 0.05", "overshoot = -1", r"spec.overshoot"),
        ("peak_motor_torque = 60.0", "peak_motor_torque = [60.0]", r"spec.peak_motor_torque"),
        ("grid = 29", "grid = 1", r"search.grid"),
        ("[verify]", "[verify]\nfoo = 1", r"verify.foo: unknown key"),
        ("band = 0.02", "band = 0.9", r"spec.band"),
    ],
)
def test_bad_tune_files_name_the_key(tmp_path, old, new, match):
    text = TUNE.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new))
    with pytest.raises(ConfigError, match=match):
        load_tune(path)
    assert main(["tune", str(path), "--out", str(tmp_path / "o")]) == 2

"""Dynamic identification (jointlab.studies.identify) and the calibrate command: exact recovery of the base
parameters, physical realization, degenerate excitation, noise, the 7R arm, the payoff."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from jointlab.studies import identify as idf
from jointlab.studies.calibration import calibrate, calibrated_urdf, load_calibration, parse_calibration, run_excitation
from jointlab.cli.main import main
from jointlab.errors import ConfigError
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.arm.params import ArmParams
from jointlab.plant.mujoco_plant import Plant
from jointlab.arm.urdf import params_from_urdf

from calibration_fixtures import calibration_fixtures
from conftest import REPO

CAL = REPO / "experiments" / "calibrate_2r.toml"

cfg, result = calibration_fixtures(CAL)


def test_base_parameter_count_of_planar_chains():
    # planar n-chain with armature and friction: ZZR, MXR, MZR per link, n-1 armatures, n frictions
    for n in (1, 2, 5):
        lengths = (0.7,) * n
        model = idf.planar_model(lengths)
        basis = idf.base_parameters(model)
        assert basis.rank == 5 * n - 1
        T, names = idf.planar_transform(model, basis, lengths)  # raises if the grouping is wrong
        assert len(names) == basis.rank


def test_base_map_reproduces_the_full_regressor():
    model = idf.planar_model((1.0, 0.8, 0.6))
    basis = idf.base_parameters(model, seed=3)
    rng = np.random.default_rng(11)
    q, dq, ddq = rng.normal(size=(3, 20, 3))
    W = idf.regressor(model, model.createData(), q, dq, ddq)
    pi = rng.normal(size=W.shape[1])
    np.testing.assert_allclose(W[:, basis.independent] @ basis.map(pi), W @ pi, rtol=1e-10, atol=1e-10)


def test_noise_free_identification_recovers_the_true_base_parameters(result):
    rel = idf.relative_errors(result.estimate.beta, result.beta_true)
    assert rel.max() < 1e-6
    assert result.estimate.rank == result.basis.rank == 9
    assert result.estimate.condition < 1e3
    assert np.all(result.estimate.residual_rms < 1e-8 * result.estimate.tau_rms)


def test_held_torque_is_its_mean_over_each_samples_own_interval():
    """tau_k is held over [t_k, t_k + dt): over [t_k - dt/2, t_k + dt/2) its mean is (tau_{k-1} + tau_k)/2."""
    tau = np.array([[1.0, -2.0], [3.0, 0.0], [5.0, 4.0]])
    np.testing.assert_array_equal(idf.held_torque_at_samples(tau), [[1.0, -2.0], [2.0, -1.0], [4.0, 2.0]])


def test_filtered_noise_free_data_identify_the_continuous_motion(result, cfg):
    """On the converged plant the logged q are samples of the continuous motion: the filter's q, q̇, q̈
    at t_k with the held torque centred on t_k give the base parameters to 1e-3 relative. Pairing
    tau_k itself, which acts from t_k on, half a period late, is off by more than 3e-3 (the Euler
    plant's discrete motion, whose second difference at t_k is exactly tau_k's acceleration, hid it)."""
    from scipy.signal import savgol_filter

    r = calibrate(cfg, run=result.run, noise=idf.NoiseModel(), filtered=True)
    assert np.linalg.norm(r.estimate.beta - r.beta_true) / np.linalg.norm(r.beta_true) < 1e-3
    run, noise = result.run, idf.NoiseModel()
    data = idf.measured_data(run.trajectory, run.exact.tau, run.dt, noise)
    win = int(round(noise.window / run.dt)) | 1
    h = win // 2
    late = savgol_filter(np.asarray(run.exact.tau), window_length=win, polyorder=noise.polyorder, axis=0)[h:-h]
    est = idf.estimate(idf.planar_model(cfg.lengths), r.basis, dataclasses.replace(data, tau=late))
    assert np.linalg.norm(est.beta - r.beta_true) / np.linalg.norm(r.beta_true) > 3e-3


def test_excitation_respects_its_limits(result, cfg):
    traj = result.run.trajectory
    assert np.all(np.abs(traj.u).max(axis=0) <= np.asarray(cfg.excitation.max_motor_torque))
    s = result.run.reference.sample(np.linspace(0, result.run.reference.period, 2001))
    assert np.all(np.abs(s.dq).max(axis=0) <= np.asarray(cfg.excitation.max_speed) * (1 + 1e-9))
    assert np.all(np.abs(s.ddq).max(axis=0) <= np.asarray(cfg.excitation.max_acceleration) * (1 + 1e-9))
    # the reference's derivatives are consistent with its positions (central differences)
    h = 1e-5
    t = np.array([0.3, 1.7, 3.1])
    ds = (result.run.reference.sample(t + h).q - result.run.reference.sample(t - h).q) / (2 * h)
    np.testing.assert_allclose(ds, result.run.reference.sample(t).dq, rtol=1e-6, atol=1e-7)


def test_realization_is_physical_and_dynamically_identical_to_the_plant(result, cfg):
    p = result.params
    assert all(0 <= d <= length for d, length in zip(p.com_offsets, p.lengths))
    assert all(i > 0 for i in p.inertias) and all(m > 0 for m in p.masses)
    assert p != cfg.arm  # a different realization of the same base class ...
    plant = Plant.from_params(cfg.arm)
    model = ControllerModel.from_params(p)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, dq = rng.uniform(-3, 3, (2, 2))
        plant.set_state(q, dq)
        np.testing.assert_allclose(model.mass_matrix(q), plant.mass_matrix(), rtol=0, atol=1e-9)   # ... same M
        np.testing.assert_allclose(model.nonlinear(q, dq), plant.bias() + plant.friction(), rtol=0, atol=1e-9)  # C, g, F_v


def test_rerunning_calibration_reproduces_the_committed_urdf(result):
    assert calibrated_urdf(result) == (REPO / "models" / "arm2r_calibrated.urdf").read_text()  # same bytes
    committed = params_from_urdf(REPO / "models" / "arm2r_calibrated.urdf")
    for name in ("masses", "lengths", "com_offsets", "inertias", "gear_ratios", "viscous_friction", "rotor_inertias"):
        np.testing.assert_allclose(getattr(committed, name), getattr(result.params, name), rtol=1e-9, atol=1e-12, err_msg=name)


@pytest.mark.parametrize("amplitude, found", [([1.2, 0.0], None), ([0.0, 0.0], None)])
def test_degenerate_excitation_is_a_config_error_with_both_ranks(cfg, amplitude, found):
    bad = dataclasses.replace(cfg, excitation=dataclasses.replace(cfg.excitation, amplitude=tuple(amplitude)))
    with pytest.raises(ConfigError, match=r"excitation: the regressor on this trajectory has rank [0-8], but the 9 base parameters need rank 9"):
        run_excitation(bad)


def test_torque_limit_is_enforced(cfg):
    bad = dataclasses.replace(cfg, excitation=dataclasses.replace(cfg.excitation, max_motor_torque=(30.0, 60.0)))
    with pytest.raises(ConfigError, match=r"excitation.max_motor_torque\[0\]: tracking the excitation needed"):
        run_excitation(bad)


def test_noise_degrades_gracefully(result, cfg):
    errors = []
    for std in (1e-5, 1e-4, 1e-3):
        r = calibrate(cfg, run=result.run, noise=idf.NoiseModel(std=std))
        errors.append(np.linalg.norm(r.estimate.beta - r.beta_true) / np.linalg.norm(r.beta_true))
    assert errors[0] < errors[1] < errors[2]
    assert errors[0] < 1e-2  # a 10 µrad sensor still gives the parameters to better than 1 %
    counts = [calibrate(cfg, run=result.run, noise=idf.NoiseModel(counts_per_rev=c)).estimate.beta for c in (2**12, 2**20)]
    err = [np.linalg.norm(b - result.beta_true) for b in counts]
    assert err[1] < err[0]


def test_realize_planar_raises_masses_when_the_prior_is_infeasible(result):
    prior = result.run.prior.replace(masses=(0.5, 0.5))  # m2 d2 = 5 kg m cannot fit on a 1 m link with 0.5 kg
    r = idf.realize_planar(result.phi, prior, (1.0, 1.0))
    assert r.params.masses[1] >= 5.0
    assert any("raised" in note for note in r.notes)


def test_seven_joint_arm_base_parameters_from_fourier_excitation():
    from jointlab.control import make_controller
    from jointlab.sim import simulate
    from jointlab.arm.urdf import drives_from_urdf

    mjcf, urdf = REPO / "models" / "iiwa14.xml", REPO / "models" / "iiwa14.urdf"
    if not (mjcf.is_file() and urdf.is_file()):
        pytest.skip("models/iiwa14.xml/.urdf not present")
    plant = Plant.from_file(mjcf)
    text = urdf.read_text()
    drives = drives_from_urdf(text)
    cm = ControllerModel.from_robot_urdf(text, drives)
    model = pin.buildModelFromXML(text)
    basis = idf.base_parameters(model, samples=200)
    n = plant.n
    exc = idf.fourier_excitation(n, base_frequency=0.2, harmonics=5, seed=3, center=np.zeros(n),
                                 amplitude=0.8, max_speed=1.0, max_acceleration=3.0)
    ctrl = make_controller("pd_g", {"kp": 2000.0, "kd": 200.0}, cm, dt=plant.control_period)
    s0 = exc.sample([0.0])
    traj = simulate(plant, ctrl, exc, duration=exc.period, q0=s0.q[0], dq0=s0.dq[0])[0]
    assert traj.complete
    data = idf.excitation_data(plant, traj)
    est = idf.estimate(model, basis, data)
    truth = basis.map(idf.standard_parameters(model, plant.model.dof_armature, plant.model.dof_damping))
    assert np.max(idf.relative_errors(est.beta, truth)) < 1e-6


def test_calibrated_fbl_beats_mismatched_fbl_on_the_real_experiments():
    from jointlab.experiments.files import load_experiment
    from jointlab.experiments.runner import run_experiment

    def fbl(name):
        res = run_experiment(load_experiment(REPO / "experiments" / f"{name}.toml").select(["fbl"]))
        e = np.linalg.norm(res.runs[0].trajectory.e, axis=1)
        return e[-1], np.sqrt(np.mean(e**2))

    reg_nom, reg_mis, reg_cal = (fbl(f"regulation{s}") for s in ("", "_mismatch", "_calibrated"))
    assert reg_cal[0] * 10 <= reg_mis[0]  # final error: >= 10x better than the mismatched model
    assert reg_cal[0] <= 10 * reg_nom[0] + 1e-12  # and back to the nominal one
    trk_nom, trk_mis, trk_cal = (fbl(f"tracking{s}") for s in ("", "_mismatch", "_calibrated"))
    assert trk_cal[1] <= 1.05 * trk_nom[1]  # tracking RMS back to nominal (which is sampling-limited)
    assert trk_cal[1] * 3 <= trk_mis[1]


def test_bad_calibration_files_name_the_key(tmp_path):
    base = CAL.read_text()
    cases = [
        (base.replace("max_speed = [2.5, 3.0]", "max_speed = [2.5, -3.0]"), r"excitation.max_speed\[1\]"),
        (base.replace("harmonics = 5", "harmonics = 0"), r"excitation.harmonics"),
        (base.replace('type = "pp_dr"', 'type = "nope"'), r"controller.type: unknown controller"),
        (base.replace("polyorder = 5", "polyorder = 1"), r"noise.polyorder"),
        (base.replace("[identification]", "[identification]\nbogus = 1"), r"identification.bogus: unknown key"),
        (base.replace('urdf = "../models/arm2r_calibrated.urdf"', 'urdf = "x.txt"'), r"output.urdf"),
    ]
    for i, (text, match) in enumerate(cases):
        path = tmp_path / f"bad{i}.toml"
        path.write_text(text)
        with pytest.raises(ConfigError, match=match):
            load_calibration(path)
    assert main(["calibrate", str(tmp_path / "bad0.toml"), "--out", str(tmp_path / "o")]) == 2


def test_calibrate_cli_writes_its_outputs(tmp_path, cfg):
    text = CAL.read_text().replace('urdf = "../models/arm2r_calibrated.urdf"', f'urdf = "{tmp_path / "m" / "cal.urdf"}"')
    text = text.replace("periods = 4", "periods = 1").split("# --noise-study")[0]  # no study, no payoff
    path = tmp_path / "cal.toml"
    path.write_text(text)
    assert main(["calibrate", str(path), "--out", str(tmp_path / "out"), "--force"]) == 0  # [output] urdf outside --out
    for name in ("calibration.md", "calibration.json", "excitation.csv", "cal.urdf"):
        assert (tmp_path / "out" / name).is_file()
    assert (tmp_path / "m" / "cal.urdf").read_text() == (tmp_path / "out" / "cal.urdf").read_text()
    ControllerModel.from_urdf(tmp_path / "m" / "cal.urdf")

"""Calibration of a [robot] arm (jointlab.studies.calibration.robot) and physically consistent realization
(jointlab.studies.consistent): the iiwa 14's base parameters from the command line, a written URDF that is
physical and has the plant's dynamics, the payoff under mismatch, and the errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest

from jointlab.studies import identify as idf
from jointlab.studies.calibration import calibrate, load_calibration, run_excitation
from jointlab.studies.calibration.prior import prior_model
from jointlab.studies.calibration.robot import standard_of
from jointlab.cli.main import main
from jointlab.studies.consistent import consistent_parameters, pseudo_inertia, scaled_eigenvalues, link_scales
from jointlab.errors import ConfigError, ModelError
from jointlab.plant.mujoco_plant import Plant

from calibration_fixtures import calibration_fixtures
from conftest import REPO

CAL = REPO / "experiments" / "calibrate_iiwa14.toml"
URDF = REPO / "models" / "iiwa14.urdf"

cfg, result = calibration_fixtures(CAL)


def test_pseudo_inertia_is_positive_definite_exactly_for_physical_bodies():
    rng = np.random.default_rng(1)
    for _ in range(200):
        m = rng.uniform(0.1, 5)
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        principal = rng.uniform(0.01, 1, 3)
        body = pin.Inertia(m, rng.normal(scale=0.2, size=3), R @ np.diag(principal) @ R.T)
        triangle = all(principal[i] + principal[j] > principal[k] for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)))
        assert (np.linalg.eigvalsh(pseudo_inertia(body.toDynamicParameters()))[0] > 0) == triangle


def test_iiwa_base_parameters_are_recovered_from_its_calibration_file(result):
    assert result.basis.rank == 55 and len(result.basis.names) == 84
    assert result.estimate.rank == 55
    assert np.max(idf.relative_errors(result.estimate.beta, result.beta_true)) < 1e-6


def test_written_model_is_physical_and_has_the_plants_dynamics(result, cfg):
    pi = standard_of(result.urdf_text)
    n = cfg.n
    for j in range(n):
        assert np.linalg.eigvalsh(pseudo_inertia(pi[10 * j : 10 * j + 10]))[0] > 0, f"link {j + 1}"
    assert np.all(pi[10 * n :] >= 0)  # armature, friction
    # the prior's masses differ from the truth: a different body with the same base parameters ...
    assert not np.allclose(pi[: 10 * n], result.pi_true[: 10 * n], rtol=1e-3)
    # ... and the same M(q), C(q, dq) dq + g(q) + F_v dq as the MuJoCo plant
    model = prior_model(result.urdf_text)
    plant = Plant.from_file(cfg.robot.mjcf)
    rng = np.random.default_rng(2)
    for _ in range(20):
        q, dq = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
        plant.set_state(q, dq)
        M = plant.mass_matrix()
        np.testing.assert_allclose(model.mass_matrix(q), M, rtol=0, atol=1e-7 * np.abs(M).max())
        bias = plant.bias() + plant.friction()
        np.testing.assert_allclose(model.nonlinear(q, dq), bias, rtol=0, atol=1e-7 * np.abs(bias).max())


def test_the_committed_calibrated_urdf_is_what_the_command_writes(result):
    committed = standard_of((REPO / "models" / "iiwa14_calibrated.urdf").read_text())
    np.testing.assert_allclose(committed, standard_of(result.urdf_text), rtol=1e-8, atol=1e-12)
    # and its kinematics are the nominal URDF's
    a, b = pin.buildModelFromXML(URDF.read_text()), pin.buildModelFromXML((REPO / "models" / "iiwa14_calibrated.urdf").read_text())
    for j in range(1, a.njoints):
        np.testing.assert_array_equal(a.jointPlacements[j].homogeneous, b.jointPlacements[j].homogeneous)


def test_consistency_moves_a_nonphysical_nearest_point_onto_a_physical_one(result):
    # from the mismatched prior the nearest point of the affine set is not physical (links 41 %
    # longer put the prior's COMs far out); the realization must move it and keep B pi = beta
    found = result.consistent
    B = result.basis.matrix
    S, D = link_scales(result.pi_prior, 7)
    pi0 = result.pi_prior + S * np.linalg.lstsq(B * S, result.estimate.beta - B @ result.pi_prior, rcond=None)[0]
    assert scaled_eigenvalues(pi0, D)[:, 0].min() < 0
    assert found.moved and found.min_eigenvalues.min() > 0
    np.testing.assert_allclose(B @ found.pi, result.estimate.beta, rtol=0, atol=1e-9 * np.abs(result.estimate.beta).max())


def test_the_penalty_hessian_is_the_derivative_of_its_gradient():
    from jointlab.studies.consistent import _penalty, _penalty_hessian

    rng = np.random.default_rng(3)
    links = []
    for _ in range(3):
        body = pin.Inertia.Random()
        body.mass = 2.0
        links.append(body.toDynamicParameters())
    prior = np.concatenate(links + [np.full(3, 0.1), np.full(3, 0.5)])
    S, D = link_scales(prior, 3)
    pi = prior + S * rng.normal(scale=0.8, size=prior.size)  # far from physical: many active terms
    assert _penalty(pi, S, D)[0] > 0
    H = _penalty_hessian(pi, S, D)
    h = 1e-7
    fd = np.column_stack([(_penalty(pi + h * e, S, D)[1] - _penalty(pi - h * e, S, D)[1]) / (2 * h) for e in np.eye(pi.size)])
    np.testing.assert_allclose(H, fd, rtol=0, atol=1e-6 * np.abs(H).max())


def test_the_realization_does_not_depend_on_the_last_bits_of_the_estimate(result):
    # the optimum is unique; a change of the estimate at rounding level (another BLAS) must move
    # the model by far less than the URDF's resolution (1e-9 of each link's scale), so that reruns
    # elsewhere write the same URDF
    from jointlab.studies.calibration.robot import URDF_RESOLUTION

    S, _ = link_scales(result.pi_prior, 7)
    rng = np.random.default_rng(4)
    for _ in range(5):
        beta = result.estimate.beta * (1 + 1e-14 * rng.standard_normal(result.estimate.beta.size))
        other = consistent_parameters(result.basis.matrix, beta, result.pi_prior)
        assert np.max(np.abs((other.pi - result.consistent.pi) / S)) < 1e-3 * URDF_RESOLUTION


def test_an_impossible_estimate_is_a_model_error(result):
    beta = result.estimate.beta.copy()
    # j7.Izz is a base parameter of its own: a negative inertia about joint 7's axis, which no body has
    izz = [k for k, i in enumerate(result.basis.independent) if result.basis.names[i] == "j7.Izz"]
    assert len(izz) == 1 and result.basis.labels()[izz[0]] == "j7.Izz"
    beta[izz[0]] = -0.01
    with pytest.raises(ModelError, match=r"no physically consistent model .* link 7"):
        consistent_parameters(result.basis.matrix, beta, result.pi_prior)


def test_calibrated_fbl_on_the_iiwa_is_back_to_its_nominal_error():
    from jointlab.experiments.files import load_experiment
    from jointlab.experiments.runner import run_experiment

    def final(name):
        res = run_experiment(load_experiment(REPO / "experiments" / f"{name}.toml").select(["fbl"]))
        return np.linalg.norm(res.runs[0].trajectory.e, axis=1)[-1]

    nominal, mismatched, calibrated = (final(f"iiwa14_regulation{s}") for s in ("", "_mismatch", "_calibrated"))
    assert mismatched > 1e-4  # the mismatch costs fbl its exact convergence ...
    assert calibrated < 1e-9 and calibrated * 1e4 < mismatched  # ... and calibration gives it back


def test_calibrate_cli_on_the_iiwa(tmp_path):
    text = CAL.read_text().replace('urdf = "../models/iiwa14_calibrated.urdf"', f'urdf = "{tmp_path / "cal.urdf"}"')
    text = text.replace("periods = 2", "periods = 1").replace('"../models/', f'"{REPO / "models"}/')
    text = text.split("# --noise-study")[0]  # no study, no payoff
    path = tmp_path / "cal.toml"
    path.write_text(text)
    assert main(["calibrate", str(path), "--out", str(tmp_path / "out"), "--force"]) == 0  # [output] urdf outside --out
    summary = json.loads((tmp_path / "out" / "calibration.json").read_text())
    assert summary["base_parameters"] == 55 and summary["max_relative_error"] < 1e-6
    assert summary["urdf_base_error"] < 1e-6
    assert (tmp_path / "cal.urdf").read_text() == (tmp_path / "out" / "cal.urdf").read_text()
    assert "| j7 |" in (tmp_path / "out" / "calibration.md").read_text()


def test_bad_robot_calibration_files_name_the_key(tmp_path, capsys):
    base = CAL.read_text().replace('"../models/', f'"{REPO / "models"}/').replace("../models/iiwa14_calibrated.urdf", str(tmp_path / "c.urdf"))
    cases = [
        (base.replace("[robot]", "[arm]\nmasses = [1.0, 1.0]\n\n[robot]"), r"robot: give either \[arm\]"),
        (base.replace("[identification]", "[identification]\nlengths = [1.0]"), r"identification.lengths: a \[robot\]"),
        (base.replace("iiwa14.xml", "nope.xml"), r"robot.mjcf: no such file"),
        (base.replace("amplitude = 0.8 ", "amplitude = [0.8, 0.8] "), r"excitation.amplitude"),
        (base.replace('urdf = "' + str(REPO / "models") + '/iiwa14.urdf"', f'urdf = "{REPO / "models" / "arm2r.urdf"}"'),
         r"robot: iiwa14.xml has 7 joints but arm2r.urdf has 2"),
    ]
    for i, (text, match) in enumerate(cases):
        path = tmp_path / f"bad{i}.toml"
        path.write_text(text)
        with pytest.raises(ConfigError, match=match):
            load_calibration(path)
        assert main(["calibrate", str(path), "--out", str(tmp_path / f"o{i}")]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "Traceback" not in err


def test_degenerate_robot_excitation_gives_both_ranks(cfg):
    still = list(cfg.excitation.amplitude)
    still[6] = 0.0  # joint 7 never moves
    bad = dataclasses.replace(cfg, excitation=dataclasses.replace(cfg.excitation, amplitude=tuple(still)))
    with pytest.raises(ConfigError, match=r"rank \d+, but the 55 base parameters need rank 55"):
        run_excitation(bad)


def test_noisy_data_fall_back_to_the_consistency_constrained_fit(result, cfg):
    # with 10 µrad of encoder noise the plain estimate of the 7R has no physical realization
    # (link 7's inertia is ~1e-3 kg m^2); the constrained fit must give a physical model that
    # explains the data as well (its torque residual within 1 % of the unconstrained one's)
    noisy = calibrate(cfg, run=result.run, noise=idf.NoiseModel(std=1e-5))
    with pytest.raises(ModelError):
        consistent_parameters(noisy.basis.matrix, noisy.estimate.beta, noisy.pi_prior)
    assert noisy.constrained
    pi = standard_of(noisy.urdf_text)
    for j in range(cfg.n):
        assert np.linalg.eigvalsh(pseudo_inertia(pi[10 * j : 10 * j + 10]))[0] > 0, f"link {j + 1}"
    unconstrained = float(np.sqrt(np.mean(noisy.estimate.residual_rms**2)))
    assert unconstrained <= noisy.consistent.torque_residual <= 1.01 * unconstrained
    error = np.linalg.norm(noisy.beta_written - noisy.beta_true) / np.linalg.norm(noisy.beta_true)
    assert error < 0.05


def test_a_calibration_that_fails_leaves_no_output_folder(tmp_path, capsys):
    text = CAL.read_text().replace('"../models/', f'"{REPO / "models"}/').replace("amplitude = 0.8 ", "amplitude = 0.0 ")
    text = text.replace(str(REPO / "models") + "/iiwa14_calibrated.urdf", str(tmp_path / "c.urdf")).split("# --noise-study")[0]
    path = tmp_path / "still.toml"
    path.write_text(text)
    assert main(["calibrate", str(path), "--out", str(tmp_path / "out"), "--force"]) == 2  # [output] urdf outside --out
    assert "need rank 55" in capsys.readouterr().err
    assert not (tmp_path / "out").exists() and not (tmp_path / "c.urdf").exists()

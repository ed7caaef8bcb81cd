"""The excitation: a Fourier reference designed to excite every base parameter, tracked on the
plant by the file's controller built on the prior model, within the file's torque limits."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from jointlab.errors import ConfigError
from jointlab.studies.calibration.prior import kinematics_model, prior_model, prior_of, prior_urdf
from jointlab.studies.calibration.spec import CalibrationConfig


@dataclass
class ExcitationRun:
    """The excitation as run on the plant: reference, trajectory, exact data, the prior model."""

    reference: Any
    trajectory: Any
    exact: Any  # IdentificationData
    prior: Any  # ArmParams (planar) or the prior URDF text ([robot])
    plant: Any
    dt: float


def excitation_reference(cfg: CalibrationConfig):
    """The file's Fourier excitation (:func:`identify.fourier_excitation`), within its speed and
    acceleration limits."""
    from jointlab.studies import identify as idf

    e = cfg.excitation
    return idf.fourier_excitation(
        cfg.n, base_frequency=e.base_frequency, harmonics=e.harmonics, seed=e.seed, center=e.center,
        amplitude=e.amplitude, max_speed=e.max_speed, max_acceleration=e.max_acceleration,
    )


def run_excitation(cfg: CalibrationConfig, model=None, basis=None) -> ExcitationRun:
    """Check the designed excitation's rank, track it on the plant, check the torque limits."""
    from jointlab.studies import identify as idf
    from jointlab.control import make_controller
    from jointlab.model.pinocchio_model import ControllerModel
    from jointlab.plant.mujoco_plant import Plant
    from jointlab.sim import simulate

    ref = excitation_reference(cfg)
    if model is None:
        model = kinematics_model(cfg)
    basis = basis or idf.base_parameters(model, samples=cfg.samples, seed=cfg.basis_seed)
    duration = cfg.excitation.periods * ref.period
    # the designed trajectory must excite every base parameter (checked before running anything)
    t = np.arange(0.0, ref.period, 0.01)
    s = ref.sample(t)
    W1 = idf.data_regressor(model, basis, idf.IdentificationData(s.q, s.dq, s.ddq, np.zeros_like(s.q)))
    idf.check_rank(W1, basis.rank, where="excitation")
    if cfg.robot is None:
        prior = prior_of(cfg)
        plant = Plant.from_params(cfg.arm)
        controller_model = ControllerModel.from_params(prior)
    else:
        prior = prior_urdf(cfg)
        plant = Plant.from_file(cfg.robot.mjcf, expected_joints=cfg.robot.n)
        controller_model = prior_model(prior)
    ctrl = make_controller(cfg.controller_type, cfg.controller_gains, controller_model, dt=plant.control_period, where="controller")
    s0 = ref.sample([0.0])
    traj = simulate(plant, ctrl, ref, duration=duration, q0=s0.q[0], dq0=s0.dq[0])[0]
    if not traj.complete:
        raise ConfigError(f"controller: the excitation run diverged ({traj.failure}); expected a stabilizing controller")
    peak = np.abs(traj.u).max(axis=0)
    for i, (p, lim) in enumerate(zip(peak, cfg.excitation.max_motor_torque)):
        if p > lim:
            raise ConfigError(
                f"excitation.max_motor_torque[{i}]: tracking the excitation needed {p:.4g} N·m at motor {i + 1}, above the "
                f"limit {lim:g} N·m; expected a smaller amplitude, max_speed or max_acceleration"
            )
    return ExcitationRun(reference=ref, trajectory=traj, exact=idf.excitation_data(plant, traj), prior=prior, plant=plant,
                         dt=plant.control_period)

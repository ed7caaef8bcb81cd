"""What a calibration knows before it runs: the arm's kinematics (taken as known) and the model
one starts from (the plant's parameters, or ``robot.urdf``, perturbed when the file has
``[mismatch]``), which tracks the excitation and supplies what the base parameters leave free."""

from __future__ import annotations

from pathlib import Path

from jointlab.arm.params import ArmParams
from jointlab.studies.calibration.spec import CalibrationConfig


def prior_of(cfg: CalibrationConfig) -> ArmParams:
    """The model one starts from: the plant's parameters, perturbed when [mismatch] is given."""
    from jointlab.experiments.models import mismatched_arm

    return mismatched_arm(cfg.arm, cfg.mismatch)[0]


def prior_urdf(cfg: CalibrationConfig) -> str:
    """The URDF one starts from: ``robot.urdf``, perturbed when the file has ``[mismatch]``."""
    from jointlab.arm.robot import perturb_urdf

    text = Path(cfg.robot.urdf).read_text()
    if cfg.mismatch is None:
        return text
    return perturb_urdf(text, cfg.mismatch.n_r, cfg.mismatch.seed, per_link=cfg.mismatch.per_link)[0]


def prior_model(text: str):
    """The controller model of a URDF text, with the drives its transmissions declare."""
    from jointlab.model.pinocchio_model import ControllerModel
    from jointlab.arm.urdf import drives_from_urdf

    return ControllerModel.from_robot_urdf(text, drives_from_urdf(text))


def kinematics_model(cfg: CalibrationConfig):
    """Pinocchio model of the known kinematics the regressor is built on: the planar chain of
    ``identification.lengths``, or ``robot.urdf``."""
    if cfg.robot is None:
        from jointlab.studies import identify as idf

        return idf.planar_model(cfg.lengths)
    import pinocchio as pin

    return pin.buildModelFromXML(Path(cfg.robot.urdf).read_text())

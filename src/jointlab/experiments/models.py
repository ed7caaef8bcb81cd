"""The two sides of an experiment, each built in one place: the plant and the controller's model.

The plant is what the file names as the real arm (``[arm]`` parameters or a ``[robot]`` MJCF).
The controller's model is what the controllers believe: the same arm, perturbed by ``[mismatch]``
(the report's eq. 28-29), read from ``controller_model = "x.urdf"``, or a ``[robot]``'s URDF. The
controller's side never reads the plant (DESIGN.md, "Data flow").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from jointlab.arm.params import ArmParams, perturbation
from jointlab.errors import ModelError
from jointlab.experiments.files import Experiment, Mismatch
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.plant.mujoco_plant import Plant


@dataclass(frozen=True)
class ControllerSide:
    """The controller's model of an experiment and the record of how it was drawn.

    Attributes
    ----------
    model : ControllerModel
        What the controllers believe.
    info : dict or None
        The mismatch record written to each run's JSON (``n_r``, ``seed``, ``per_link``, ``k``,
        ``draws``, ``policy``), ``{"urdf": path}`` for a file-given model, None for the nominal one.
    """

    model: ControllerModel
    info: dict[str, Any] | None


def mismatched_arm(arm: ArmParams, mismatch: Mismatch | None) -> tuple[ArmParams, dict[str, Any] | None]:
    """The planar arm the controller believes in: ``arm`` perturbed by ``mismatch`` (eq. 28-29).

    Parameters
    ----------
    arm : ArmParams
        The plant's (true) parameters.
    mismatch : Mismatch or None
        ``n_r``, ``seed`` and ``per_link`` of the draw; None keeps ``arm``.

    Returns
    -------
    params : ArmParams
        The perturbed parameters (``arm`` itself when ``mismatch`` is None).
    info : dict or None
        The draw's record (``n_r``, ``seed``, ``per_link``, ``k``, ``draws``, ``policy``), None
        when ``mismatch`` is None.
    """
    if mismatch is None:
        return arm, None
    draw = perturbation(arm, mismatch.n_r, mismatch.seed, per_link=mismatch.per_link)
    info = {
        "n_r": draw.n_r,
        "seed": draw.seed,
        "per_link": mismatch.per_link,
        "k": draw.k.tolist(),
        "draws": draw.draws,
        "policy": "redraw",
    }
    return draw.params, info


def controller_side(exp: Experiment) -> ControllerSide:
    """The controller's model of ``exp`` with the record of its mismatch.

    Parameters
    ----------
    exp : Experiment
        A validated experiment. Its ``arm`` (or ``robot.urdf``), ``mismatch`` and
        ``controller_model`` decide the model; to vary the arm or the mismatch (as a sweep does),
        pass ``dataclasses.replace(exp, arm=..., mismatch=...)``.

    Returns
    -------
    ControllerSide
        For a ``[robot]``: its URDF, perturbed by ``[mismatch]`` when given, with the drives the URDF
        carries and gravity ``robot.gravity`` [m/s²] along −z. For an ``[arm]``: the URDF of
        ``controller_model`` (gravity of ``arm``), else ``arm`` perturbed by ``[mismatch]``, else
        ``arm`` itself.
    """
    if exp.robot is not None:
        from jointlab.arm.robot import perturb_urdf
        from jointlab.arm.urdf import drives_from_urdf, read_urdf

        _, text = read_urdf(exp.robot.urdf)
        info = None
        try:
            if exp.mismatch is not None:
                text, info = perturb_urdf(text, exp.mismatch.n_r, exp.mismatch.seed, per_link=exp.mismatch.per_link)
            model = ControllerModel.from_robot_urdf(text, drives_from_urdf(text), gravity=exp.robot.gravity)
        except ModelError as exc:  # name the file: the messages below say only "URDF"
            message = str(exc)
            raise ModelError(message if message.startswith(str(exp.robot.urdf)) else f"{exp.robot.urdf}: {message}") from None
        return ControllerSide(model, info)
    if exp.controller_model is not None:
        model = ControllerModel.from_urdf(exp.controller_model, gravity=exp.arm.gravity)
        return ControllerSide(model, {"urdf": str(exp.controller_model)})
    params, info = mismatched_arm(exp.arm, exp.mismatch)
    return ControllerSide(ControllerModel.from_params(params), info)


def controller_model(exp: Experiment) -> ControllerModel:
    """The controller's model of the validated experiment ``exp``: the Pinocchio model its
    controllers are designed on and run with (:func:`controller_side` without the mismatch record)."""
    return controller_side(exp).model


def plant(exp: Experiment) -> Plant:
    """The MuJoCo plant of the validated experiment ``exp``, built from ``arm`` or loaded from
    ``robot.mjcf``: a fresh plant (its own ``MjModel`` and ``MjData``), integrated as ``exp.plant`` says."""
    if exp.robot is not None:
        return Plant.from_file(exp.robot.mjcf, expected_joints=exp.robot.n, options=exp.plant)
    return Plant.from_params(exp.arm, options=exp.plant)

"""Calibration files to objects: :func:`load_calibration` reads and validates one, every bad key a
ConfigError naming its path.

The file names the plant (``[arm]``, a planar arm, or ``[robot]`` with ``mjcf`` and ``urdf`` for
any serial arm: see :mod:`jointlab.studies.calibration.robot`), the model one starts from
(``[mismatch]``, as in the experiment files: the excitation is tracked by a controller built on it,
and it supplies the parameters the base parameters leave free), the excitation, the tracking
controller, the identification options, the sensor model and where the calibrated URDF goes::

    name = "calibrate_2r"
    [mismatch]            n_r = 0.5, seed = 1                   (optional)
    [excitation]          base_frequency [Hz], harmonics, periods, seed, center [rad],
                          amplitude [rad], max_speed [rad/s], max_acceleration [rad/s²],
                          max_motor_torque [N·m]
    [controller]          type = "pp_dr", its gains
    [identification]      lengths [m] (known kinematics; default the plant's), samples, seed
    [noise]               std [rad], counts_per_rev, window [s], polyorder, seed
    [output]              urdf = "../models/arm2r_calibrated.urdf"   (relative to the file)
    [noise_study]         std = [...], counts_per_rev = [...], experiment, controller
    [payoff]              regulation = [nominal, mismatched, calibrated files], tracking = [...],
                          controllers = ["fbl", "pp_dr"]
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from jointlab.arm.params import ArmParams
from jointlab.schema.core import validate
from jointlab.schema.kinds import CalibrationFile, Excitation

TOP_KEYS = tuple(CalibrationFile.model_fields)
EXCITATION_KEYS = tuple(Excitation.model_fields)


@dataclass(frozen=True)
class ExcitationSpec:
    """The Fourier excitation and the limits it must respect (see :func:`identify.fourier_excitation`)."""

    base_frequency: float
    harmonics: int
    periods: int
    seed: int
    center: tuple[float, ...]
    amplitude: tuple[float, ...]
    max_speed: tuple[float, ...]
    max_acceleration: tuple[float, ...]
    max_motor_torque: tuple[float, ...]


@dataclass(frozen=True)
class CalibrationConfig:
    """A validated calibration file."""

    name: str
    description: str
    arm: ArmParams | None
    #: the model one starts from (:class:`jointlab.experiments.files.Mismatch`: n_r, seed, per_link), or None
    mismatch: Any
    excitation: ExcitationSpec
    controller_type: str
    controller_gains: Mapping[str, Any]
    lengths: tuple[float, ...]
    samples: int
    basis_seed: int
    noise: Any  # identify.NoiseModel
    urdf: Path | None
    noise_std: tuple[float, ...] = ()
    noise_counts: tuple[int, ...] = ()
    noise_experiment: Path | None = None
    noise_controller: str = "fbl"
    payoff: tuple[tuple[str, tuple[Path, Path, Path]], ...] = ()
    payoff_controllers: tuple[str, ...] = ("fbl", "pp_dr")
    source: Path | None = None
    #: a [robot] arm (MJCF plant, URDF nominal model and kinematics) instead of the planar ``arm``
    robot: Any = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.robot.n if self.robot is not None else self.arm.n


def parse_calibration(data: Mapping[str, Any], *, source: Path | None = None) -> CalibrationConfig:
    """Validate a parsed calibration TOML document through the schema
    (:class:`jointlab.schema.kinds.CalibrationFile`) once the arm's joint count is known (shapes,
    bounds, per-joint lengths); paths relative to ``source``, and the controller's
    ``module:Class`` found beside it first."""
    from jointlab.control import controller_class, controller_type
    from jointlab.experiments.files import Mismatch, arm_of
    from jointlab.studies.identify import NoiseModel

    base = source.parent if source is not None else None
    arm, robot, n = arm_of(CalibrationFile, data, base)
    section = data.get("controller")
    if isinstance(section, dict) and isinstance(section.get("type"), str):  # the class before the files it runs
        controller_class(controller_type(section["type"], beside=base), where="controller.type")
    doc = validate(CalibrationFile, data, base=base, n=n)

    e = doc.excitation
    exc = ExcitationSpec(base_frequency=e.base_frequency, harmonics=e.harmonics, periods=e.periods, seed=e.seed,
                         center=e.center or (0.0,) * n, amplitude=e.amplitude, max_speed=e.max_speed,
                         max_acceleration=e.max_acceleration, max_motor_torque=e.max_motor_torque)
    ctype = controller_type(doc.controller.type, beside=base)
    cls = controller_class(ctype, where="controller.type")
    gains = doc.controller.gains()
    if "name" in doc.controller.given():
        gains = {"name": doc.controller.name, **gains}  # a calibration's one controller has no label: a gain named name
    cls.gains_type.from_mapping(gains, where="controller")
    ident = doc.identification
    lengths = () if robot is not None else (ident.lengths or tuple(arm.lengths))
    noise = NoiseModel(**{k: getattr(doc.noise, k) for k in doc.noise.given()})
    study = doc.noise_study
    mismatch = None if doc.mismatch is None else Mismatch(doc.mismatch.n_r, doc.mismatch.seed, doc.mismatch.per_link)
    return CalibrationConfig(
        name=doc.name, description=doc.description, arm=arm, mismatch=mismatch, excitation=exc,
        controller_type=ctype, controller_gains=gains, lengths=lengths, samples=ident.samples, basis_seed=ident.seed,
        noise=noise, urdf=doc.output.urdf, noise_std=study.std, noise_counts=study.counts_per_rev,
        noise_experiment=study.experiment, noise_controller=study.controller,
        payoff=doc.payoff.triples(base or Path.cwd()), payoff_controllers=doc.payoff.controllers, source=source, robot=robot,
    )


def load_calibration(path: str | Path) -> CalibrationConfig:
    """Read and validate a calibration file (ConfigError with the file name and key path)."""
    from jointlab.experiments.files import load_file

    return load_file(path, "calibration", parse_calibration)

"""Experiment files (TOML) to validated objects. Nothing in a file is evaluated as code.

A file names the arm, the optional model mismatch, the initial state, the reference, and the
controllers with their gains::

    name = "regulation"            # letters, digits, '_' and '-'
    description = "..."
    duration = 2.0                 # [s]
    [arm]                          # optional: ArmParams fields; omitted -> the report's Table 1
    [mismatch]                     # optional: the controller's model is perturbed (eq. 28-29)
    n_r = 0.5
    seed = 3
    per_link = false
    [initial]
    q = [0.0, 0.0]                 # [rad]
    dq = [0.0, 0.0]                # [rad/s], optional
    [reference]
    kind = "constant"              # constant | sinusoid | report_eq27 | quintic | circle
    q = [1.5707963267948966, -1.5707963267948966]
    [[controllers]]
    type = "fbl"                   # built-in, "module:Class" (beside this file or on the path) or an entry point
    name = "fbl"                   # optional label, defaults to type; unique
    kp = 22500.0                   # the controller's gains
    [comparisons]                  # optional figure groups: name = [labels]
    pp_vs_pp_dr = ["pp", "pp_dr"]

The optional ``[plant]`` table says what the real arm adds to the ideal twin (torque limits,
encoders, delay, dry friction, elastic joints, a payload; :mod:`jointlab.plant.options`);
``plant = "realistic"`` (or ``preset = "realistic"`` inside the table, whose other keys override
it) takes a sourced preset for the arm (:mod:`jointlab.plant.presets`).

Instead of ``[mismatch]`` a file may give ``controller_model = "path.urdf"`` (relative to the file),
a URDF written by jointlab. Instead of ``[arm]`` (a planar arm built from parameters) a file may
name any serial arm as ``[robot]`` with ``mjcf = "plant.xml"`` and ``urdf = "model.urdf"``
(relative to the file), and optionally ``gravity = 9.81`` [m/s², along −z; default 9.81]: the plant
is the MJCF, the controller's model the URDF with its drives under that gravity (the plant's
gravity is the MJCF's own). Every error is a :class:`ConfigError` naming the key path.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from jointlab.plant.options import PlantOptions
from jointlab.sim import references as refs
from jointlab.control import controller_class, controller_type
from jointlab.errors import ConfigError, ModelError
from jointlab.arm.params import STANDARD_GRAVITY, ArmParams
from jointlab.io.runs import RESERVED_NAMES
from jointlab.io.validate import read_toml
from jointlab.schema.core import validate
from jointlab.schema.kinds import ExperimentFile
from jointlab.schema import sections
from jointlab.schema.sections import MAX_DURATION  # noqa: F401 - re-exported: a file's longest horizon [s]

TOP_KEYS = tuple(ExperimentFile.model_fields)


@dataclass(frozen=True)
class Mismatch:
    """n_r (eq. 29), seed of the generator, one k per link and kind or per kind."""

    n_r: float
    seed: int
    per_link: bool = False


@dataclass(frozen=True)
class RobotSpec:
    """A serial arm given by files: the MJCF plant and the URDF controller model, with joint count.

    ``gravity`` [m/s², along −z] is what the controller's model assumes; the plant keeps the
    gravity its MJCF sets (the controller's side never reads the plant).
    """

    mjcf: Path
    urdf: Path
    n: int
    gravity: float = STANDARD_GRAVITY


@dataclass(frozen=True)
class ControllerSpec:
    """One controller run of an experiment: its label, registered type and gains table."""

    label: str
    type: str
    gains: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """A validated experiment file."""

    name: str
    description: str
    duration: float
    arm: ArmParams | None
    mismatch: Mismatch | None
    controller_model: Path | None
    q0: tuple[float, ...]
    dq0: tuple[float, ...]
    reference: refs.Reference
    reference_table: Mapping[str, Any]
    controllers: tuple[ControllerSpec, ...]
    comparisons: tuple[tuple[str, tuple[str, ...]], ...] = ()
    source: Path | None = None
    robot: RobotSpec | None = None
    plant: PlantOptions = dataclasses.field(default_factory=PlantOptions)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.robot.n if self.robot is not None else self.arm.n

    def select(self, labels: list[str]) -> "Experiment":
        """The same experiment with only the named controllers (ConfigError for unknown names)."""
        known = [c.label for c in self.controllers]
        for label in labels:
            if label not in known:
                raise ConfigError(f"--controllers: unknown controller {label!r} in {self.name}; expected some of: {', '.join(known)}")
        keep = tuple(c for c in self.controllers if c.label in labels)
        return dataclasses.replace(self, controllers=keep)


def parse_reference(table: Any, arm: ArmParams | None, *, n: int | None = None, where: str = "reference") -> refs.Reference:
    """A reference from its table; ``kind`` selects the shape. ``arm`` is the planar arm, if any
    (the circle needs its link lengths); ``n`` the joint count when there is none."""
    n = arm.n if arm is not None else n
    section = table if isinstance(table, sections.Section) else validate(_ReferenceTable, {"reference": table}, n=n).reference
    return reference_of(section, arm, n=n, where=where)


class _ReferenceTable(sections.Section):
    reference: sections.Reference


def reference_of(section: Any, arm: ArmParams | None, *, n: int, where: str = "reference") -> refs.Reference:
    """The reference object of a validated ``[reference]`` section, for an arm of ``n`` joints."""
    zeros = (0.0,) * n
    try:
        if section.kind == "constant":
            return refs.Constant(section.q)
        if section.kind == "report_eq27":
            if n != 2:
                raise ConfigError(f"{where}.kind: report_eq27 is the report's 2R law; the arm has {n} joints")
            return refs.report_eq27(q0=section.q0 or zeros)
        if section.kind == "sinusoid":
            return refs.Sinusoid(offset=section.offset, amplitude=section.amplitude, omega=section.omega,
                                 phase=section.phase or zeros)
        if section.kind == "quintic":
            return refs.Quintic(q_start=section.q_start, q_goal=section.q_goal, duration=section.duration,
                                t_start=section.t_start)
        if arm is None:
            raise ConfigError(f"{where}.kind: the circle needs a planar [arm], not a [robot]")
        return refs.CartesianCircle(arm, center=section.center, radius=section.radius, period=section.period,
                                    elbow=section.elbow)
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(where) else f"{where}: {msg}") from None


def parse_experiment(data: Mapping[str, Any], *, source: Path | None = None) -> Experiment:
    """Validate a parsed TOML document (or a mapping built in Python: NumPy numbers are numbers).

    The schema (:class:`jointlab.schema.kinds.ExperimentFile`) checks the document once the arm
    (and so its joint count) is known (:func:`arm_of`): shapes, types, bounds and the length of
    every per-joint list. What needs more than the document is checked here: the model files
    load, the controller classes import, the names are unique, the preset fits the arm.
    """
    base = source.parent if source is not None else None
    arm, robot, n = arm_of(ExperimentFile, data, base)
    doc = validate(ExperimentFile, data, base=base, n=n)

    mismatch = None if doc.mismatch is None else Mismatch(doc.mismatch.n_r, doc.mismatch.seed, doc.mismatch.per_link)
    controller_model = None if doc.controller_model is None else _controller_model(doc.controller_model, n)
    specs: list[ControllerSpec] = []
    for i, entry in enumerate(doc.controllers):
        specs.append(controller_spec(entry, f"controllers[{i}]", base, specs))
    plant = _plant(data.get("plant", {}), arm, robot, n)
    sections.check_horizon(doc.duration, plant.control_period)  # a preset's period too
    labels = [s.label for s in specs]
    for key, members in doc.comparisons.items():
        for m in members:
            if m not in labels:
                raise ConfigError(f"comparisons.{key}: unknown controller {m!r}; expected some of: {', '.join(labels)}")

    return Experiment(
        name=doc.name,
        description=doc.description,
        duration=doc.duration,
        arm=arm,
        mismatch=mismatch,
        controller_model=controller_model,
        q0=doc.initial.q or (0.0,) * n,
        dq0=doc.initial.dq or (0.0,) * n,
        reference=reference_of(doc.reference, arm, n=n),
        reference_table=dict(data["reference"]),
        controllers=tuple(specs),
        comparisons=tuple((key, tuple(members)) for key, members in doc.comparisons.items()),
        source=source,
        robot=robot,
        plant=plant,
    )


def arm_of(kind: type, data: Any, base: Path | None) -> tuple[ArmParams | None, RobotSpec | None, int]:
    """(planar arm, robot, joint count) of a document of ``kind`` that has ``[arm]`` or ``[robot]``:
    the two sections validated by the schema first (the joint count sizes every per-joint list),
    the robot's model files loaded."""
    if not isinstance(data, Mapping):
        validate(kind, data)  # the schema's "expected a table"
    if "robot" in data and "arm" in data:
        raise ConfigError("robot: give either [arm] (a planar arm) or [robot] (model files), not both")
    if "robot" in data:
        robot = robot_spec(validate(sections.Robot, data["robot"], where="robot", base=base))
        return None, robot, robot.n
    arm = validate(sections.Arm, data.get("arm", {}), where="arm").params()
    return arm, None, arm.n


def controller_spec(entry: sections.Controller, where: str, base: Path | None, others: list[ControllerSpec]) -> ControllerSpec:
    """The :class:`ControllerSpec` of a validated ``[[controllers]]`` entry: its class found (a
    ``module:Class`` beside the file first), its label unique, its gains' names known."""
    ctype = controller_type(entry.type, beside=base)
    cls = controller_class(ctype, where=f"{where}.type")
    label = entry.name if entry.name is not None else validate_label(cls.name if ":" in str(ctype) else ctype, f"{where}.name")
    if label.lower() in RESERVED_NAMES:
        raise ConfigError(f"{where}.name: {label!r} is a name the run folder uses for its own files; "
                          f"expected another name (reserved: {', '.join(sorted(RESERVED_NAMES))})")
    if label.lower() in (s.label.lower() for s in others):  # case-folding file systems: one file
        raise ConfigError(f"{where}.name: {label!r} is used twice; each controller needs its own name")
    gains = entry.gains()
    cls.gains_type.from_mapping(gains, where=where)  # unknown gains caught here, values at build
    return ControllerSpec(label=label, type=ctype, gains=gains)


def validate_label(value: Any, where: str) -> str:
    """A controller label that did not come from the file (a class's name): the schema's name rule."""
    from jointlab.io.validate import check_name

    return check_name(where, value)


def _controller_model(path: Path, n: int) -> Path:
    """``controller_model``: a URDF jointlab wrote, that Pinocchio loads, with the arm's joints."""
    from jointlab.arm.urdf import params_from_urdf

    try:
        believed = params_from_urdf(path)
        import pinocchio as pin

        from jointlab.model.pinocchio_model import _quiet_stderr

        with _quiet_stderr():  # urdfdom prints its complaints to fd 2 before Pinocchio raises
            pin.buildModelFromUrdf(str(path))
    except ModelError as exc:
        raise ConfigError(f"controller_model: {exc}") from None
    except ConfigError as exc:
        raise ConfigError(f"controller_model: {path.name} holds invalid parameters: {exc}") from None
    except Exception as exc:  # Pinocchio's own parser errors
        raise ConfigError(f"controller_model: Pinocchio could not load {path.name}: {str(exc).strip()}") from None
    if believed.n != n:
        raise ConfigError(f"controller_model: {path.name} has {believed.n} joints, the arm has {n}")
    return path


def _plant(value: Any, arm: ArmParams | None, robot: RobotSpec | None, n: int) -> PlantOptions:
    """The ``[plant]`` table, or ``plant = "<preset>"`` (:mod:`jointlab.plant.presets`, chosen by the arm)."""
    from jointlab.plant.presets import plant_options

    return plant_options(value, arm=arm, mjcf=robot.mjcf if robot is not None else None, n=n)


def parse_robot(table: Any, source: Path | None) -> RobotSpec:
    """A ``[robot]`` table validated (:class:`jointlab.schema.sections.Robot`, paths relative to
    ``source``) and loaded (:func:`robot_spec`)."""
    return robot_spec(validate(sections.Robot, table, where="robot", base=source.parent if source is not None else None))


def robot_spec(section: sections.Robot) -> RobotSpec:
    """Check that both model files load and have the same number of joints."""
    import mujoco
    import pinocchio as pin

    mjcf, urdf = section.mjcf, section.urdf
    try:
        nv_plant = mujoco.MjModel.from_xml_path(str(mjcf)).nv
    except ValueError as exc:
        raise ConfigError(f"robot.mjcf: MuJoCo could not load {mjcf.name}: {str(exc).strip().splitlines()[0]}") from None
    try:
        from jointlab.model.pinocchio_model import _quiet_stderr

        with _quiet_stderr():  # urdfdom prints its complaints to fd 2 before Pinocchio raises
            nv_model = pin.buildModelFromUrdf(str(urdf)).nv
    except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
        raise ConfigError(f"robot.urdf: Pinocchio could not load {urdf.name}: {str(exc).strip().splitlines()[0]}") from None
    if nv_plant != nv_model:
        raise ConfigError(f"robot: {mjcf.name} has {nv_plant} joints but {urdf.name} has {nv_model}")
    return RobotSpec(mjcf=mjcf, urdf=urdf, n=int(nv_plant), gravity=section.gravity)


def load_file(path: str | Path, kind: str, parse: Callable[..., Any]) -> Any:
    """The file ``path`` of ``kind`` (read as :func:`~jointlab.io.validate.read_toml` reads it),
    validated by ``parse(data, source=path)``; an error as one ConfigError led by the file's name."""
    path = Path(path)
    data, _ = read_toml(path, kind)
    try:
        return parse(data, source=path)
    except (ConfigError, ModelError) as exc:
        raise ConfigError(f"{path.name}: {exc}") from None


def load_experiment(path: str | Path) -> Experiment:
    """Read and validate an experiment file."""
    return load_file(path, "experiment", parse_experiment)

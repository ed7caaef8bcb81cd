"""The sections shared by jointlab's file kinds, each defined once: ``[arm]``, ``[robot]``,
``[mismatch]``, ``[initial]``, ``[reference]``, ``[[controllers]]``, ``[plant]`` / ``[[plants]]``.

Bounds that are not a type's own (a mass > 0) carry their physical reason here, beside the value:

* initial positions: :data:`MAX_POSITION` [rad]; initial velocities: :data:`MAX_VELOCITY` [rad/s];
* plant values: :data:`PLANT_BOUNDS` (torque, speed, stiffness, ...), :data:`MAX_POSITION_NOISE`;
* the run's rows: :data:`MAX_ROWS` control periods (see :func:`check_horizon`).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Optional, Union

from pydantic import BeforeValidator, Discriminator, Field, Tag, model_validator

from jointlab.schema.core import (Choice, Doc, FilePath, Flag, Name, Number, Section, Seed, Strings, Text, Vector, Whole,
                                  fail, is_number, shown)

#: Largest |q| [rad] of an initial state: 16 turns. A revolute joint's angle beyond a few turns
#: only winds the same pose again, and the report's stiffest position gain (fbl, kp = 22500
#: rad/s²) times this stays far below the 1e10 N·m MuJoCo zeroes a command at.
MAX_POSITION = 100.0
#: Largest |q̇| [rad/s] of an initial state: 1000 rad/s (about 9500 rpm at the joint) is above the
#: no-load speed of any motor after its gear (the iiwa's fastest joint: 2.4 rad/s).
MAX_VELOCITY = 1000.0
#: Largest standard deviation of the position noise [rad]: a sensor whose noise is a radian does
#: not measure a joint (its whole range is a few radians); the calibration noise study has the same bound.
MAX_POSITION_NOISE = 1.0
#: Most rows (control periods) a run may have: 1000 s at the report's 1 ms. Each row holds the
#: state, reference and torques of every joint; the bound keeps a run's arrays within memory
#: whatever the control period (1e-6 s for 1000 s would be a billion rows).
MAX_ROWS = 1_000_000
#: Longest horizon a file may ask for [s] (a million control steps at 1 ms).
MAX_DURATION = 1000.0
#: Largest gravity [m/s²] of a [robot]'s controller model: the planar arm's own bound
#: (``jointlab.arm.params.LIMITS``), so that both arms take the same values.
MAX_GRAVITY = 1e9

# ---- [arm] ----------------------------------------------------------------------------------------


def _arm_values(value: Any) -> Any:
    """An [arm] entry: a list of numbers (the arm's own checks give the bounds and lengths)."""
    import numpy as np

    if isinstance(value, (str, bytes, dict)) or not isinstance(value, (list, tuple, np.ndarray)) and not is_number(value):
        fail(f"expected a list of numbers (one per link), got {shown(value)}")
    if isinstance(value, (list, tuple, np.ndarray)):
        if len(value) > 100_000:
            fail(f"expected at most 100 links, got {len(value)} values")
        for i, item in enumerate(value):
            if not is_number(item):
                fail(f"expected a number, got {shown(item)}", key=f"[{i}]")
    return value


def _arm_number(value: Any) -> Any:
    if not is_number(value):
        fail(f"expected a number in m/s², got {shown(value)}")
    return value


ArmValues = Annotated[Any, BeforeValidator(_arm_values), Doc("one number per link")]


class Arm(Section):
    """A planar arm by its parameters (the report's Table 1 when omitted); the values' bounds are
    :class:`~jointlab.arm.params.ArmParams`' own (``LIMITS``)."""

    TABLE = "a table of arm parameters"
    masses: Optional[ArmValues] = Field(None, description="link masses [kg]; their count is the joint count (default 2 links of 10 kg)")
    lengths: Optional[ArmValues] = Field(None, description="link lengths [m] (default 1.0)")
    com_offsets: Optional[ArmValues] = Field(None, description="centre of mass from the joint along the link [m], 0 <= d <= l (default 0.5)")
    inertias: Optional[ArmValues] = Field(None, description="link inertias about the COM [kg·m²] (default the slender rod m·l²/12)")
    gear_ratios: Optional[ArmValues] = Field(None, description="K_r per joint (default 4)")
    viscous_friction: Optional[ArmValues] = Field(None, description="F_v per joint [N·m·s/rad] (default 1)")
    rotor_inertias: Optional[ArmValues] = Field(None, description="J_m per joint [kg·m²], motor side (default 1e-2)")
    gravity: Optional[Annotated[Any, BeforeValidator(_arm_number), Doc("number", "m/s²")]] = Field(
        None, description="gravity along -z of the vertical plane [m/s²] (default 9.81)")

    def params(self, where: str = "arm"):
        """The :class:`~jointlab.arm.params.ArmParams` of the given keys (their value checks)."""
        from jointlab.arm.params import ArmParams

        return ArmParams.from_dict({k: getattr(self, k) for k in self.given()}, where=where)


# ---- [robot] --------------------------------------------------------------------------------------
class Robot(Section):
    """Any serial arm by its model files: the MJCF is the plant, the URDF the controller's model."""

    mjcf: FilePath() = Field(description="the plant's MJCF file, relative to the file")
    urdf: FilePath() = Field(description="the controller model's URDF file, relative to the file")
    gravity: Number(ge=0, le=MAX_GRAVITY, unit="m/s²", expected="a finite number >= 0 [m/s², along -z]") = Field(
        9.81, description="gravity of the controller's model, along -z [m/s²] (the plant keeps its MJCF's)")


# ---- [mismatch] -----------------------------------------------------------------------------------
#: The nominal-real weight n_r of eq. 29 [-] in files ([mismatch], a sweep's grid).
Weight = Number(ge=0, le=10.0)
#: n_r in a Python call (``perturbation``, ``perturb_urdf``): finite and >= 0, unbounded above (a
#: study may push a draw past any physical arm to see the redraw policy give up).
AnyWeight = Number(ge=0)


class Mismatch(Section):
    """The controller's model perturbed by the report's eq. 28-29."""

    n_r: Weight = Field(description="the nominal-real weight of eq. 29 [-]")
    seed: Seed = Field(description="seed of the draw")
    per_link: Flag = Field(False, description="one k per link and kind (else one per kind, as eq. 29)")


# ---- [initial] ------------------------------------------------------------------------------------
class Initial(Section):
    """The initial state (rest at the zero position when omitted)."""

    q: Optional[Vector(ge=-MAX_POSITION, le=MAX_POSITION, unit="rad",
                       expected=f"a position from {-MAX_POSITION:g} to {MAX_POSITION:g} rad")] = Field(
        None, description="initial joint positions [rad] (default 0)")
    dq: Optional[Vector(ge=-MAX_VELOCITY, le=MAX_VELOCITY, unit="rad/s",
                        expected=f"a velocity from {-MAX_VELOCITY:g} to {MAX_VELOCITY:g} rad/s")] = Field(
        None, description="initial joint velocities [rad/s] (default 0)")


# ---- [reference] ----------------------------------------------------------------------------------
class Constant(Section):
    """q_d(t) = q."""

    kind: Text = Field(description='"constant"')
    q: Vector(unit="rad") = Field(description="the set point [rad]")


class ReportEq27(Section):
    """The report's tracking law of eq. 27 (a 2R only)."""

    kind: Text = Field(description='"report_eq27"')
    q0: Optional[Vector(unit="rad")] = Field(None, description="its q0 [rad] (default 0)")


class Sinusoid(Section):
    """q_d(t) = offset + amplitude·sin(omega·t + phase), per joint."""

    kind: Text = Field(description='"sinusoid"')
    offset: Vector(unit="rad") = Field(description="[rad]")
    amplitude: Vector(unit="rad") = Field(description="[rad]")
    omega: Vector(unit="rad/s") = Field(description="angular frequency [rad/s], at most π/control_period (the loop's Nyquist frequency)")
    phase: Optional[Vector(unit="rad")] = Field(None, description="[rad] (default 0)")


class Quintic(Section):
    """A rest-to-rest quintic from q_start to q_goal."""

    kind: Text = Field(description='"quintic"')
    q_start: Vector(unit="rad") = Field(description="[rad]")
    q_goal: Vector(unit="rad") = Field(description="[rad]")
    duration: Number(gt=0, unit="s") = Field(description="time of the move [s]")
    t_start: Number(ge=0, unit="s") = Field(0.0, description="start of the move [s]")


class Circle(Section):
    """The tip on a Cartesian circle (a planar 2R [arm])."""

    kind: Text = Field(description='"circle"')
    center: Vector(length=2, unit="m") = Field(description="centre (x, z) [m]")
    radius: Number(gt=0, unit="m") = Field(description="[m]")
    period: Number(gt=0, unit="s") = Field(description="one turn [s], at least 2·control_period (the Nyquist period)")
    elbow: Choice(("up", "down")) = Field("up", description="the inverse kinematics' branch")


#: The reference kinds, by the ``kind`` that names them.
REFERENCES = {"constant": Constant, "report_eq27": ReportEq27, "sinusoid": Sinusoid, "quintic": Quintic, "circle": Circle}


def _reference_kind(value: Any) -> str | None:
    if isinstance(value, Section):
        return f"kind={value.kind}"
    if isinstance(value, dict):
        return f"kind={value['kind']}" if isinstance(value.get("kind"), str) else "kind=<missing>"
    return None


Reference = Annotated[Union[tuple(Annotated[m, Tag(f"kind={k}")] for k, m in REFERENCES.items())], Discriminator(_reference_kind)]


# ---- [[controllers]] ------------------------------------------------------------------------------
def _controller_type(value: Any) -> Any:
    if isinstance(value, type):
        return value
    if not isinstance(value, str) or not value:
        fail(f"expected a controller name (built-in, module:Class or entry point), got {shown(value)}")
    return value


class Controller(Section):
    """One controller: its type, a label, and its gains (checked by the controller's own Gains)."""

    OPEN = True
    type: Annotated[Any, BeforeValidator(_controller_type), Doc("controller name")] = Field(
        description='built-in name, "module:Class" (found beside the file first) or an entry point')
    name: Optional[Name] = Field(None, description="the label (file names, figures); default the type's name; unique")

    def gains(self) -> dict[str, Any]:
        """The gains: every key but type and name (the controller's Gains validates them)."""
        return dict(self.model_extra or {})


def _controllers(value: Any) -> Any:
    if not isinstance(value, (list, tuple)) or not value:
        fail(f"expected a non-empty array of tables ([[controllers]]), got {shown(value)}")
    return value


Controllers = Annotated[tuple[Controller, ...], BeforeValidator(_controllers)]


# ---- [plant] --------------------------------------------------------------------------------------
#: Upper bounds of the [plant]'s per-joint values, each with its reason.
PLANT_BOUNDS = {
    "torque_limit": (1e9, "N·m", "motor-side peak torque; MuJoCo zeroes a command beyond 1e10 N·m"),
    "speed_limit": (1e6, "rad/s", "motor no-load speed; 1e6 rad/s is a thousand times a servo motor's"),
    "encoder_counts": (2.0**40, "", "counts per motor revolution; 2**40 resolves 6e-12 rad, below a double's angle at 2π"),
    "coulomb": (1e9, "N·m", "joint-side dry friction, as torque_limit"),
    "joint_stiffness": (1e10, "N·m/rad", "the stiffest gearboxes are about 1e7 N·m/rad; above 1e10 no substep count "
                        "resolves the spring (ω·h stays past RK4's stability bound)"),
    "joint_damping": (1e9, "N·m·s/rad", "the transmission's damping, as torque_limit"),
}


def _per_joint(name: str, positive: bool, whole: bool = False):
    bound, unit, _ = PLANT_BOUNDS[name]

    def check(value: Any) -> Any:
        if value is None:
            return None
        items = list(value) if isinstance(value, (list, tuple)) else [value]
        expected = (f"{'positive' if positive else 'non-negative'} finite numbers (one or one per joint)"
                    f"{' at most ' + format(bound, 'g') + (' ' + unit if unit else '') if bound else ''}")
        if not items or len(items) > 100_000:
            fail(f"expected {expected}, got {shown(value)}")
        out = []
        for item in items:
            if not is_number(item) or not math.isfinite(float(item)) or item < 0 or (positive and item == 0) or item > bound:
                fail(f"expected {expected}, got {shown(value)}")
            out.append(float(item))
        if whole and any(c != int(c) for c in out):
            fail(f"expected whole counts per revolution, got {out}")
        return tuple(out)

    return Annotated[Optional[tuple[float, ...]], BeforeValidator(check),
                     Doc("number or one per joint", unit, f"{'> 0' if positive else '>= 0'}, <= {bound:g}")]


class Payload(Section):
    """A point mass at the tip that the controller's model does not know."""

    TABLE = "a table with mass [kg] and offset [m, 3 numbers]"
    mass: Number(gt=0, le=1e6, unit="kg", expected="a mass > 0 kg (at most 1e6 kg)") = Field(description="[kg]")
    offset: Vector(length=3, unit="m", expected="3 finite numbers [m]") = Field((0.0, 0.0, 0.0), description="from the tip, in the tip's frame [m]")


def _integrators() -> tuple[str, ...]:
    return ("Euler", "implicit", "implicitfast", "RK4")


class Plant(Section):
    """How the plant integrates a control period and what the real arm adds to the ideal twin
    (:class:`jointlab.plant.options.PlantOptions`). Every realism key is off by default."""

    control_period: Number(ge=1e-6, le=1.0, unit="s", expected="a period in [1e-6, 1] s") = Field(
        1e-3, description="the controller's period [s]; its torque is held over it")
    integrator: Choice(_integrators(), sep=" ") = Field("RK4", description="MuJoCo's integrator")
    substeps: Whole(1, 10_000) = Field(2, description="physics steps per control period")
    torque_limit: _per_joint("torque_limit", True) = Field(None, description="motor-side peak torque [N·m]")
    speed_limit: _per_joint("speed_limit", True) = Field(None, description="motor no-load speed [rad/s] (needs torque_limit)")
    encoder_counts: _per_joint("encoder_counts", True, whole=True) = Field(None, description="counts per motor revolution")
    position_noise: Number(ge=0, le=MAX_POSITION_NOISE, unit="rad",
                           expected=f"a standard deviation >= 0 rad (at most {MAX_POSITION_NOISE:g} rad)") = Field(
        0.0, description="Gaussian noise on the measured position [rad]")
    seed: Seed = Field(0, description="seed of the measurement noise")
    velocity: Choice(("exact", "difference"), sep=" ") = Field("exact", description='"exact" or "difference" (of the measured position)')
    velocity_cutoff_hz: Optional[Number(gt=0, le=1e6, unit="Hz", expected="a frequency > 0 Hz (at most 1e6 Hz)")] = Field(
        None, description='low-pass of the differenced velocity [Hz] (needs velocity = "difference")')
    delay_periods: Whole(0, 1000) = Field(0, description="periods between a sample and its torque")
    coulomb: _per_joint("coulomb", False) = Field(None, description="joint-side dry friction [N·m]")
    joint_stiffness: _per_joint("joint_stiffness", True) = Field(None, description="elastic transmission [N·m/rad]")
    joint_damping: _per_joint("joint_damping", False) = Field(None, description="its damping [N·m·s/rad] (needs joint_stiffness)")
    payload: Optional[Payload] = Field(None, description="a tip mass unknown to the controller's model")

    @model_validator(mode="after")
    def _together(self) -> "Plant":
        if self.speed_limit is not None and self.torque_limit is None:
            fail("needs plant.torque_limit (the stall torque the line falls from)", key="speed_limit")
        if self.velocity_cutoff_hz is not None and self.velocity != "difference":
            fail('filters the differenced velocity; needs velocity = "difference"', key="velocity_cutoff_hz")
        if self.joint_damping is not None and self.joint_stiffness is None:
            fail("is the damping of the elastic transmission; needs plant.joint_stiffness", key="joint_damping")
        return self


#: The keys of the [plant] table (its integration, then what a real arm adds).
PLANT_KEYS = tuple(Plant.model_fields)


class PlantTable(Plant):
    """A file's ``[plant]``: :class:`Plant` keys, optionally over a sourced preset's
    (:mod:`jointlab.plant.presets`)."""

    preset: Optional[Text] = Field(None, description="a preset for this arm (realistic, realistic_loaded)")
    preset_keys: Optional[Strings(what="the preset's keys")] = Field(
        None, description="only these keys of the preset (default all)")

    @model_validator(mode="after")
    def _preset(self) -> "PlantTable":
        if self.preset_keys is not None and self.preset is None:
            fail("chooses keys of a preset; give plant.preset too", key="preset_keys")
        return self

    def own(self) -> dict[str, Any]:
        """The [plant] keys the table gives itself (over the preset's)."""
        return {k: getattr(self, k) for k in self.given() if k in PLANT_KEYS}


def _plant_value(value: Any) -> Any:
    if isinstance(value, (str, PlantTable)):
        return value
    if not isinstance(value, dict):
        from jointlab.plant.presets import NAMES

        fail(f"expected a table or a preset name ({', '.join(NAMES)}), got {shown(value)}")
    return value


#: ``plant = "realistic"`` or a ``[plant]`` table.
PlantValue = Annotated[Union[Annotated[PlantTable, Tag("kind=table")], Annotated[str, Tag("kind=preset")]],
                       Discriminator(lambda v: "kind=preset" if isinstance(v, str) else "kind=table"),
                       BeforeValidator(_plant_value), Doc("table or preset name")]


class PlantEntry(PlantTable):
    """One entry of a sweep's ``[[plants]]`` axis: a name and a [plant] table."""

    TABLE = "a table with a name and [plant] keys or a preset"
    name: Name = Field(description="the plant's name (the results' plant column)")


def horizon_problem(duration: float, control_period: float) -> str | None:
    """What is wrong with a run of ``duration`` [s] at ``control_period`` [s], or None: the period
    longer than the run, a duration that is not a whole number of periods (it is refused, not
    rounded), or more than :data:`MAX_ROWS` rows."""
    periods = duration / control_period
    steps = round(periods)
    if steps < 1:
        return (f"{duration:g} s is shorter than one control period ({control_period:g} s); "
                "expected at least one period")
    if abs(periods - steps) > 1e-6:
        return (f"{duration:g} s is not a whole number of control periods ({control_period:g} s: "
                f"{periods:.6g} periods); expected a multiple of plant.control_period")
    if steps > MAX_ROWS:
        return (f"{duration:g} s at a control period of {control_period:g} s is {steps} rows; "
                f"expected at most {MAX_ROWS} (a longer period or a shorter run)")
    return None


def check_horizon(duration: float, control_period: float, *, where: str = "duration") -> int:
    """The number of control periods of a run; ConfigError naming ``where`` for a
    :func:`horizon_problem`."""
    from jointlab.errors import ConfigError

    problem = horizon_problem(duration, control_period)
    if problem is not None:
        raise ConfigError(f"{where}: {problem}")
    return int(round(duration / control_period))


def reference_rate(reference: Any, control_period: float, *, where: str = "reference") -> None:
    """A ConfigError when the reference changes faster than the loop can sample: a sinusoid's
    omega above the Nyquist frequency π/control_period [rad/s], or a circle's period below two
    control periods. (Run after the reference is known to be finite over the run.)"""
    from jointlab.errors import ConfigError

    nyquist = math.pi / control_period
    omega = getattr(reference, "omega", None)
    if omega is not None:
        for i, w in enumerate(omega):
            if abs(w) > nyquist:
                raise ConfigError(f"{where}.omega[{i}]: {w:g} rad/s is above the loop's Nyquist frequency π/control_period = "
                                  f"{nyquist:.6g} rad/s; expected |omega| <= {nyquist:.6g} rad/s")
    period = getattr(reference, "period", None)
    if period is not None and not callable(period) and period < 2 * control_period:
        raise ConfigError(f"{where}.period: {period:g} s is shorter than two control periods ({2 * control_period:g} s, "
                          "the Nyquist period); expected a slower circle")


__all__ = ["Arm", "Robot", "Mismatch", "Initial", "Reference", "REFERENCES", "Controller", "Controllers", "Plant",
           "PlantTable", "PlantEntry", "PlantValue", "Payload", "PLANT_KEYS", "PLANT_BOUNDS", "Weight", "AnyWeight",
           "check_horizon", "horizon_problem", "reference_rate", "MAX_POSITION", "MAX_VELOCITY", "MAX_POSITION_NOISE",
           "MAX_ROWS", "MAX_DURATION", "MAX_GRAVITY"]

#: Reference section class name -> its kind (for docs/files.md).
REFERENCES_BY_CLASS = {m.__name__: k for k, m in REFERENCES.items()}

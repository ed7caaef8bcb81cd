"""Sourced presets of the ``[plant]`` table: ``plant = "realistic"``, or ``preset = "realistic"``
inside a ``[plant]`` table whose other keys override the preset's.

A preset is chosen by the arm it is written for: the report's planar 2R (a planar ``[arm]`` with
two joints) or the KUKA LBR iiwa 14 (a ``[robot]`` whose MJCF model is named ``iiwa14``, as
``models/iiwa14.xml``). Every value carries its source beside it; where no public figure exists
the value is marked a *class estimate* and says what it estimates.

``preset_keys = [...]`` takes only some of a preset's keys (the realism ladder switches one
feature at a time with it, with each arm's own values)::

    [plant]
    preset = "realistic"
    preset_keys = ["torque_limit", "speed_limit"]   # default: every key of the preset
    delay_periods = 2                               # a key given here overrides the preset's

Presets:

* ``realistic``: the drives and sensors of the real arm (motor torque and speed limits, encoder,
  velocity by filtered difference, one period of delay, dry friction, elastic joints), no payload;
* ``realistic_loaded``: the same, carrying a payload the controller's model does not know.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from jointlab.errors import ConfigError
from jointlab.plant.options import KEYS, PlantOptions

#: Keys a ``[plant]`` table may hold besides :data:`jointlab.plant.options.KEYS`.
PRESET_KEYS = ("preset", "preset_keys")

#: The arms presets are written for: key -> description (for messages).
ARMS = {"2R": "the report's planar 2R (a planar [arm] with 2 joints)",
        "iiwa14": "the KUKA LBR iiwa 14 (a [robot] whose MJCF model is named 'iiwa14', models/iiwa14.xml)"}

#: Damping ratio of the elastic transmission (both arms): a class estimate of a gearbox's
#: structural damping, a few per cent of critical.
SPRING_DAMPING_RATIO = 0.05


@dataclass(frozen=True)
class Sourced:
    """A preset value and where it comes from (a citation, or "class estimate: ...")."""

    value: Any
    source: str


@dataclass(frozen=True)
class Preset:
    """A named set of ``[plant]`` keys for one arm, each with its source.

    Attributes:
        name: what files write (``plant = "realistic"``).
        arm: a key of :data:`ARMS`.
        summary: one line on what the preset is.
        values: ``[plant]`` key -> :class:`Sourced`.
    """

    name: str
    arm: str
    summary: str
    values: Mapping[str, Sourced]

    def __post_init__(self) -> None:
        for key in self.values:
            if key not in KEYS:
                raise ConfigError(f"preset {self.name!r}: {key!r} is not a [plant] key")
        PlantOptions.from_mapping(self.table())  # every preset is a valid plant

    def table(self, keys: tuple[str, ...] | None = None) -> dict[str, Any]:
        """The preset as a ``[plant]`` table (only ``keys`` when given); lists for per-joint values."""
        chosen = self.values if keys is None else {k: self.values[k] for k in keys}
        return {k: (list(v.value) if isinstance(v.value, tuple) else v.value) for k, v in chosen.items()}

    def sources(self) -> dict[str, str]:
        """Key -> its source, for documentation and run metadata."""
        return {k: v.source for k, v in self.values.items()}


def _damping(stiffness: tuple[float, ...], rotor: tuple[float, ...]) -> tuple[float, ...]:
    """2ζ√(k·J_rotor) [N·m·s/rad] per joint, ζ = SPRING_DAMPING_RATIO, J_rotor = K_r²·J_m joint side."""
    return tuple(round(2.0 * SPRING_DAMPING_RATIO * math.sqrt(k * j), 4) for k, j in zip(stiffness, rotor))


# --- the report's 2R ------------------------------------------------------------------------------
# Drives of jointlab.arm.params: K_r = 4, J_m = 1e-2 kg·m² (DEFAULT_ROTOR_INERTIA), F_v = 1 N·m·s/rad.
# Gravity load at the horizontal, joint 1: g·(m1·d1 + m2·(l1 + d2)) = 9.81·(5 + 15) = 196.2 N·m,
# i.e. 49.05 N·m at the motor through K_r = 4. The motor class is chosen to carry that.
_2R_GEAR = 4.0
_2R_ROTOR = _2R_GEAR**2 * 1e-2  # K_r²·J_m = 0.16 kg·m², joint side
_2R_PEAK = 100.0  # N·m, motor side
_2R_STIFFNESS = 1.0e5  # N·m/rad, joint side

_2R_SOURCES = {
    "torque_limit": Sourced(
        _2R_PEAK,
        "class estimate: peak torque of a brushless AC servo motor in the 190 mm frame class (e.g. "
        "Kollmorgen AKM8x, Siemens 1FK7-10x), the class whose rotor inertia is about 1e-2 kg·m², the "
        "J_m of jointlab.arm.params; no catalogue row is quoted. 100 N·m is about twice the 49 N·m "
        "(motor side) that holds the arm horizontal, so the motor can hold it and still accelerate it"),
    "speed_limit": Sourced(
        round(4500.0 * 2.0 * math.pi / 60.0, 4),
        "class estimate: 4500 rpm (471 rad/s) as the zero of the torque-speed line; motors of this "
        "class are rated at 2000-3000 rpm on a 560-600 V DC link and reach 4000-6000 rpm"),
    "encoder_counts": Sourced(
        16384,
        "class estimate: 2^14 counts per motor revolution, a resolver read at 14 bits or a 4096-line "
        "incremental encoder in quadrature, the coarse end of this motor class's feedback; through "
        "K_r = 4 the joint reads in steps of 2π/(16384·4) = 9.6e-5 rad"),
    "velocity": Sourced(
        "difference", "the drive estimates speed by the backward difference of the encoder reading"),
    "velocity_cutoff_hz": Sourced(
        100.0,
        "a choice, not a device value: a first-order velocity filter at 100 Hz (628 rad/s), 4x above "
        "the fastest loop pole of the report's gains (fbl, 150 rad/s) and below the 1 kHz loop's "
        "500 Hz Nyquist frequency"),
    "delay_periods": Sourced(
        1, "the sampled-data assumption of a 1 kHz joint loop: the torque computed from the sample at "
           "t_k is applied from t_(k+1) (computation and transport take the period)"),
    "coulomb": Sourced(
        round(0.01 * _2R_GEAR * _2R_PEAK, 4),
        "class estimate: 1 % of the joint's peak torque (K_r·100 N·m = 400 N·m): the order of a "
        "planetary gearbox's no-load running torque plus the motor's static friction, joint side"),
    "joint_stiffness": Sourced(
        _2R_STIFFNESS,
        "class estimate: low-backlash planetary gearboxes of this output class (~400 N·m) list "
        "torsional rigidities of about 30-100 N·m/arcmin (1e5-3.4e5 N·m/rad); the soft end is taken, "
        "for the couplings and the link's root in series"),
    "joint_damping": Sourced(
        _damping((_2R_STIFFNESS,), (_2R_ROTOR,))[0],
        f"class estimate: ζ = {SPRING_DAMPING_RATIO} of the rotor-spring critical damping, "
        "2ζ√(k·K_r²J_m) with K_r²J_m = 0.16 kg·m²"),
    "integrator": Sourced(
        "RK4", "not a device value: the integration the spring was checked with (see substeps)"),
    "substeps": Sourced(
        2,
        "not a device value: the springs' fastest coupled mode with the arm (K v = ω² M(q) v over links "
        "and rotors, jointlab.plant.safety.spring_modes) is at most 8.8e2 rad/s on this arm (at q2 = 0; "
        "the scalar two-mass √(k(1/J_rotor + 1/M_jj)) would say 8.1e2); RK4 in 2 substeps of 0.5 ms has "
        "ω·h = 0.44, where it damps the oscillation by < 0.01 % a step"),
}
_2R_PAYLOAD = Sourced(
    {"mass": 5.0, "offset": [0.0, 0.0, 0.0]},
    "a stated choice (the report has no payload): half a link's mass at the tip; the gravity load "
    "at the horizontal rises from 196 to 294 N·m (73.6 N·m motor side, below torque_limit)")

# --- the KUKA LBR iiwa 14 R820 ------------------------------------------------------------------
# Data sheet figures: KUKA, "Sensitive robotics_LBR iiwa" brochure, axis data table (max. torque,
# max. velocity per axis), as recorded in RobotLocomotion/drake,
# manipulation/models/iiwa_description/README.md. K_r = 160 and J_m: models/iiwa14.xml
# (jointlab.arm.iiwa docstring); they are estimates there, not KUKA data.
_IIWA_GEAR = 160.0
_IIWA_ROTOR = tuple(_IIWA_GEAR**2 * j for j in (6e-5, 6e-5, 3e-5, 3e-5, 2e-5, 1e-5, 1e-5))  # kg·m², joint side
_IIWA_TORQUE = (320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0)  # N·m, joint side
_IIWA_SPEED_DEG = (85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0)  # °/s, joint side
_IIWA_DEFLECTION = 0.02  # rad at peak torque (class estimate, see joint_stiffness)
_IIWA_STIFFNESS = tuple(t / _IIWA_DEFLECTION for t in _IIWA_TORQUE)  # N·m/rad

_IIWA_SOURCES = {
    "torque_limit": Sourced(
        tuple(round(t / _IIWA_GEAR, 6) for t in _IIWA_TORQUE),
        "KUKA LBR iiwa 14 R820 max. joint torques 320, 320, 176, 176, 110, 40, 40 N·m (KUKA brochure "
        "'Sensitive robotics_LBR iiwa', axis data, as quoted in RobotLocomotion/drake "
        "manipulation/models/iiwa_description/README.md), divided by K_r = 160 (models/iiwa14.xml)"),
    "speed_limit": Sourced(
        tuple(round(math.radians(v) * _IIWA_GEAR, 4) for v in _IIWA_SPEED_DEG),
        "KUKA LBR iiwa 14 R820 max. joint speeds 85, 85, 100, 75, 130, 135, 135 °/s (same table), "
        "times K_r = 160, in rad/s at the motor; taken as the zero of the torque-speed line, a "
        "conservative reading (a drive reaches its rated max. speed with torque to spare)"),
    "encoder_counts": Sourced(
        16384,
        "class estimate: a 14-bit absolute encoder on the motor shaft, the class of frameless-motor "
        "joint modules (KUKA does not publish the iiwa's motor encoder); through K_r = 160 the joint "
        "reads in steps of 2.4e-6 rad, finer than the 0.01° (1.7e-4 rad) link-side position sensor of "
        "the DLR LWR-III the iiwa descends from (DLR Institute of Robotics and Mechatronics, LWR-III "
        "sensors page)"),
    "velocity": Sourced(
        "difference", "the drive estimates speed by the backward difference of the encoder reading"),
    "velocity_cutoff_hz": Sourced(
        100.0,
        "a choice, not a device value: a first-order velocity filter at 100 Hz (628 rad/s), 25x above "
        "the 20-25 rad/s loop poles of the shipped iiwa gains and below the 500 Hz Nyquist frequency"),
    "delay_periods": Sourced(
        1, "the sampled-data assumption of a 1 kHz loop (the cycle of KUKA's Fast Robot Interface at "
           "its fastest): the torque from the sample at t_k is applied from t_(k+1)"),
    "coulomb": Sourced(
        tuple(round(0.01 * t, 4) for t in _IIWA_TORQUE),
        "class estimate: 1 % of each joint's peak torque, joint side, the order of a Harmonic Drive "
        "unit's no-load running torque reflected through the gear (F_v in models/iiwa14.xml is "
        "0.5 % of peak per rad/s on the same footing)"),
    "joint_stiffness": Sourced(
        tuple(round(k, 1) for k in _IIWA_STIFFNESS),
        "estimate, not a published iiwa figure (none was found): each joint is a Harmonic Drive in "
        "series with a strain-gauge torque sensor, as in the DLR LWR-III; k = peak torque / 0.02 rad "
        "(1.15° of deflection at peak torque) gives 1.6e4 N·m/rad for the large joints, the order "
        "reported for torque-sensing lightweight-robot joints"),
    "joint_damping": Sourced(
        _damping(_IIWA_STIFFNESS, _IIWA_ROTOR),
        f"class estimate: ζ = {SPRING_DAMPING_RATIO} of each rotor-spring critical damping, "
        "2ζ√(k·K_r²J_m), K_r²J_m = (1.536, 1.536, 0.768, 0.768, 0.512, 0.256, 0.256) kg·m²"),
    "integrator": Sourced(
        "RK4", "not a device value: the integration the springs were checked with (see substeps)"),
    "substeps": Sourced(
        2,
        "not a device value: the springs' fastest coupled mode with the arm (K v = ω² M(q) v over links "
        "and rotors, jointlab.plant.safety.spring_modes) stretches joint 7's spring, at 1.5e3 rad/s along "
        "the shipped tasks; RK4 in 2 substeps of 0.5 ms has ω·h = 0.75, where it damps the oscillation by "
        "0.13 % a step (against the 5 % of critical of joint_damping)"),
}
_IIWA_PAYLOAD = Sourced(
    {"mass": 14.0, "offset": [0.0, 0.0, 0.0]},
    "the rated payload of the LBR iiwa 14 R820 (KUKA data sheet: 14 kg), at the flange's tip site")


def _with_payload(values: Mapping[str, Sourced], payload: Sourced) -> dict[str, Sourced]:
    return {**values, "payload": payload}


#: (name, arm) -> Preset.
PRESETS: dict[tuple[str, str], Preset] = {
    ("realistic", "2R"): Preset("realistic", "2R", "the report's 2R on 190 mm-class servo motors, "
                                "planetary gearboxes and a 14-bit encoder", _2R_SOURCES),
    ("realistic_loaded", "2R"): Preset("realistic_loaded", "2R", "realistic, with 5 kg at the tip unknown to the model",
                                       _with_payload(_2R_SOURCES, _2R_PAYLOAD)),
    ("realistic", "iiwa14"): Preset("realistic", "iiwa14", "the iiwa 14's data-sheet torque and speed limits, "
                                    "a 14-bit motor encoder and elastic (Harmonic Drive + torque sensor) joints",
                                    _IIWA_SOURCES),
    ("realistic_loaded", "iiwa14"): Preset("realistic_loaded", "iiwa14", "realistic, with its rated 14 kg payload unknown to the model",
                                           _with_payload(_IIWA_SOURCES, _IIWA_PAYLOAD)),
}

#: Preset names, in order.
NAMES = tuple(dict.fromkeys(name for name, _ in PRESETS))


# --- choosing and applying a preset ---------------------------------------------------------------
def arm_kind(*, arm: Any = None, mjcf: str | Path | None = None) -> str | None:
    """The :data:`ARMS` key of an experiment's arm, or None when no preset is written for it.

    Args:
        arm: the planar :class:`~jointlab.arm.params.ArmParams`, or None for a [robot].
        mjcf: the [robot]'s MJCF file (its model name decides), or None for a planar arm.
    """
    if arm is not None:
        return "2R" if arm.n == 2 else None
    if mjcf is not None:
        import mujoco

        try:
            name = mujoco.MjSpec.from_file(str(mjcf)).modelname
        except (ValueError, OSError):
            return None
        return "iiwa14" if name == "iiwa14" else None
    return None


def _describe(arm: Any, mjcf: str | Path | None) -> str:
    if arm is not None:
        return f"a planar {arm.n}-joint arm"
    return f"the [robot] {Path(mjcf).name}" if mjcf is not None else "this arm"


def preset(name: Any, *, arm: Any = None, mjcf: str | Path | None = None, where: str = "plant") -> Preset:
    """The preset ``name`` for this arm; a one-line ConfigError naming ``where`` otherwise."""
    if not isinstance(name, str) or name not in NAMES:
        raise ConfigError(f"{where}: unknown preset {name!r}; expected one of: {', '.join(NAMES)}")
    kind = arm_kind(arm=arm, mjcf=mjcf)
    if kind is None:
        arms = "; ".join(ARMS.values())
        raise ConfigError(f"{where}: preset {name!r} has no values for {_describe(arm, mjcf)}; presets are written for {arms}")
    return PRESETS[(name, kind)]


def resolve(value: Any, *, arm: Any = None, mjcf: str | Path | None = None, where: str = "plant") -> dict[str, Any]:
    """A ``[plant]`` value (a preset name or a table, maybe with ``preset`` and ``preset_keys``) as a
    plain ``[plant]`` table: the preset's keys (those of ``preset_keys`` when given), then the
    table's own keys over them. Shapes and types are the schema's
    (:class:`jointlab.schema.sections.PlantTable`); which keys a preset has is checked here."""
    from jointlab.schema.core import validate_value
    from jointlab.schema.sections import PlantValue

    table = validate_value(PlantValue, value, where=where)
    if isinstance(table, str):
        return preset(table, arm=arm, mjcf=mjcf, where=where).table()
    own = table.own()
    if table.preset is None:
        return own
    chosen = preset(table.preset, arm=arm, mjcf=mjcf, where=f"{where}.preset")
    keys = table.preset_keys
    if keys is not None:
        for i, key in enumerate(keys):
            if key not in chosen.values:
                raise ConfigError(f"{where}.preset_keys[{i}]: {key!r} is not a key of preset {chosen.name!r} "
                                  f"({chosen.arm}); it has: {', '.join(chosen.values)}")
            if key in keys[:i]:
                raise ConfigError(f"{where}.preset_keys[{i}]: {key!r} is given twice")
    return {**chosen.table(keys), **own}


def plant_options(value: Any, *, arm: Any = None, mjcf: str | Path | None = None, n: int | None = None,
                  where: str = "plant") -> PlantOptions:
    """The :class:`PlantOptions` of a ``[plant]`` value (table or preset name) for this arm.

    With ``n`` (the arm's joints) every per-joint key is checked to have one value or ``n``.
    """
    options = PlantOptions.from_mapping(resolve(value, arm=arm, mjcf=mjcf, where=where), where=where)
    if n is not None:
        check_joints(options, n, where=where)
    return options


#: The per-joint keys of PlantOptions.
PER_JOINT = ("torque_limit", "speed_limit", "encoder_counts", "coulomb", "joint_stiffness", "joint_damping")


def check_joints(options: PlantOptions, n: int, *, where: str = "plant") -> None:
    """ConfigError (naming ``where``.key) when a per-joint key has neither one value nor ``n``."""
    for key in PER_JOINT:
        options.per_joint(key, n, where=where)

"""jointlab's file kinds, each composed from the shared sections of :mod:`jointlab.schema.sections`:
experiment, sweep, calibration, tune, and bench (experiment and sweep files kept for the
benchmarks). :data:`KINDS` lists them for :mod:`jointlab.schema.docs`; a new kind (a
``boundaries`` file, say) is a new :class:`~jointlab.schema.core.Section` subclass here, composed
of the same sections, and one entry in :data:`KINDS`.

These models check shapes, types, bounds and the relations a file states by itself. What needs
more than the file (the arm's joint count, a model file loaded, a controller class imported, a
preset chosen for the arm) is checked by the reader of each kind with the same messages.
"""

from __future__ import annotations

import re
from typing import Annotated, Any, ClassVar, Mapping, Optional, Union

from pydantic import BeforeValidator, Discriminator, Field, Tag, ValidationInfo, model_validator

from jointlab.schema.core import (Choice, Doc, FilePath, Flag, Name, Number, Section, Seed, Strings, Text, Vector,
                                  Whole, at, check_name, check_number, check_seed, check_whole, each, fail, is_number,
                                  is_whole, non_empty, resolve_path, shown)
from jointlab.schema.boundaries import BoundariesFile
from jointlab.schema.sections import (MAX_DURATION, Arm, Controller, Controllers, Initial, Mismatch, PlantEntry,
                                      PlantTable, PlantValue, Reference, Robot, horizon_problem)

# ---- experiment -----------------------------------------------------------------------------------


def _comparisons(value: Any) -> Any:
    if not isinstance(value, dict):
        fail(f"expected a table, got {shown(value)}")
    for key, members in value.items():
        at(key, check_name, key)
        if not isinstance(members, list) or not all(isinstance(m, str) for m in members):
            fail(f"expected a list of controller names, got {shown(members)}", key=key)
    return value


Comparisons = Annotated[dict, BeforeValidator(_comparisons), Doc("table of name = [controller names]")]


class ExperimentFile(Section):
    """An experiment: an arm, its controller's model, an initial state, a reference and the
    controllers that track it (``jointlab run``)."""

    name: Name = Field(description="the experiment's name (its output folder)")
    description: Text = Field("", description="one line shown in the summary")
    duration: Number(gt=0, le=MAX_DURATION, unit="s") = Field(
        description="the run's horizon [s]: a whole number of control periods, at most 1e6 of them")
    arm: Optional[Arm] = Field(None, description="a planar arm by its parameters (default the report's 2R)")
    robot: Optional[Robot] = Field(None, description="any serial arm by its model files (instead of [arm])")
    mismatch: Optional[Mismatch] = Field(None, description="the controller's model perturbed (eq. 28-29)")
    controller_model: Optional[FilePath(what="a path to a URDF file")] = Field(
        None, description="the controller's model as a URDF written by jointlab (instead of [mismatch])")
    initial: Initial = Field(default_factory=Initial, description="the initial state")
    reference: Reference = Field(description="q_d(t): kind = constant | report_eq27 | sinusoid | quintic | circle")
    controllers: Controllers = Field(description="the controllers, each with its gains")
    comparisons: Comparisons = Field({}, description="figure groups: name = [controller labels]")
    plant: PlantValue = Field({}, description='what the real arm adds ([plant] table or plant = "realistic")')

    @model_validator(mode="after")
    def _relations(self) -> "ExperimentFile":
        given = self.given()
        if "robot" in given and "arm" in given:
            fail("give either [arm] (a planar arm) or [robot] (model files), not both", key="robot")
        if "controller_model" in given:
            if "mismatch" in given:
                fail("give either [mismatch] or controller_model, not both", key="controller_model")
            if "robot" in given:
                fail("a [robot] names its controller model as robot.urdf", key="controller_model")
        period = self.plant.control_period if isinstance(self.plant, PlantTable) else 1e-3
        problem = horizon_problem(self.duration, period)
        if problem is not None:
            fail(problem, key="duration")
        return self


# ---- sweep ----------------------------------------------------------------------------------------
#: Most values of one axis of a sweep.
MAX_AXIS = 100_000
#: Most entries of [[plants]].
MAX_PLANTS = 1000


def Axis(check, what: str) -> Any:
    """A non-empty list of distinct values (each checked at ``[i]``), sorted."""

    def parse(value: Any) -> tuple[Any, ...]:
        out = each(non_empty(value, "a non-empty list", most=MAX_AXIS), check)
        if len(set(out)) != len(out):
            dup = next(v for v in out if out.count(v) > 1)
            fail(f"{dup!r} is given twice; each value once")
        return tuple(sorted(out))

    return Annotated[tuple, BeforeValidator(parse), Doc(f"list of {what}")]


def _seeds(value: Any) -> Any:
    if is_whole(value):
        return tuple(range(check_whole(value, 1, MAX_AXIS, f"a count from 1 to {MAX_AXIS} or a list of seeds")))
    return value


class GearRange(Section):
    """Gear ratios spaced between two bounds."""

    min: Number(gt=0, le=1e6) = Field(description="smallest K_r")
    max: Number(gt=0, le=1e6) = Field(description="largest K_r (>= min)")
    count: Whole(1, MAX_AXIS) = Field(description="number of values")
    spacing: Choice(("log", "linear")) = Field("log", description="log or linear spacing")

    @model_validator(mode="after")
    def _order(self) -> "GearRange":
        if self.max < self.min:
            fail(f"expected a value >= {self.min:g}, got {self.max!r}", key="max")
        if self.count > 1 and self.max == self.min:
            fail(f"count = {self.count} needs max > min, got min = max = {self.min!r}")
        return self

    def values(self) -> tuple[float, ...]:
        """The grid, rounded to 12 significant digits (the same on every machine and in a CSV)."""
        import numpy as np

        grid = np.geomspace(self.min, self.max, self.count) if self.spacing == "log" else np.linspace(self.min, self.max, self.count)
        return tuple(float(f"{g:.12g}") for g in grid)


def _gears_shape(value: Any) -> Any:
    if not isinstance(value, (list, tuple, dict, GearRange)):
        fail(f"expected a list of K_r or a table {{min, max, count, spacing}}, got {shown(value)}")
    return value


Gears = Annotated[Union[Annotated[Axis(lambda v: check_number(v, gt=0, le=1e6), "K_r"), Tag("kind=list")],
                        Annotated[GearRange, Tag("kind=range")]],
                  Discriminator(lambda v: "kind=range" if isinstance(v, (dict, GearRange)) else "kind=list"),
                  BeforeValidator(_gears_shape), Doc("list of K_r or {min, max, count, spacing}")]


#: A gain axis's key: ``<controller>.<gain>`` (the controller a label or a type, the gain a field name).
GAIN_KEY = re.compile(r"^(?P<controller>[^\s]+)\.(?P<gain>[A-Za-z_][A-Za-z0-9_]*)$")


def _gain_value(value: Any) -> Any:
    """One value of a gain axis: a number, true/false, a string, or a (nested) list of numbers
    (per joint, or pole pairs); what it must be is the controller's Gains' and constructor's to say."""
    if isinstance(value, (list, tuple)):
        if len(value) > MAX_AXIS:
            fail(f"expected a number, a string or a list of numbers, got a list of {len(value)} values")
        for item in value:
            if not isinstance(item, (list, tuple)) and not is_number(item):
                fail(f"expected a number, a string or a list of numbers (one per joint), got {shown(value)}")
            _gain_value(item)
        return value
    if isinstance(value, (bool, str)) or is_number(value):
        return value
    fail(f"expected a number, a string or a list of numbers (one per joint), got {shown(value)}")


def gain_axis(key: str, value: Any) -> tuple[Any, ...]:
    """The values of the gain axis ``key``: a non-empty list of distinct values, in file order (the
    sweep sorts an axis of numbers); errors name ``grid."<key>"[i]``."""
    where = f'"{key}"'
    non_empty(value, "a non-empty list of gain values", most=MAX_AXIS, key=where)
    out, seen = [], []
    for i, item in enumerate(value):
        out.append(at(f"{where}[{i}]", _gain_value, item))
        text = repr(_frozen(item))
        if text in seen:
            fail(f"{item!r} is given twice; each value once", key=f"{where}[{i}]")
        seen.append(text)
    return tuple(out)


def _frozen(value: Any) -> Any:
    """``value`` with lists as tuples and numbers as floats (1 and 1.0 are one gain)."""
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    return float(value) if is_number(value) else value


class Grid(Section):
    """The sweep's axes beyond experiments, plants and controllers; beside ``n_r``, ``seeds`` and
    ``gear_ratios``, any number of gain axes ``"<controller>.<gain>" = [values]`` (the key quoted,
    or as a table ``[grid.<controller>]`` of ``<gain> = [values]``): the controller a label of the
    base files' ``[[controllers]]`` or a type they use, the gain a field of its Gains, each value
    checked by that controller's own Gains and constructor (one number, one per joint, a list of
    poles...)."""

    OPEN = True
    OPEN_ROW: ClassVar[tuple[str, str, str]] = ('"<controller>.<gain>"', "list of gain values",
                "a gain axis: the controller a label (or type) of the base files' [[controllers]], the gain a "
                "field of its Gains, each value checked by the controller (one number, one per joint, ...); "
                "crossed with the other axes for that controller's runs")

    @classmethod
    def _keys(cls, data: Mapping) -> Any:
        out: dict[str, Any] = {}
        for key, value in data.items():
            if not isinstance(key, str):
                fail(f"expected string keys, got {shown(key)}")
            if key in cls.model_fields:
                out[key] = value
            elif "." not in key and isinstance(value, Mapping):  # [grid.pd] kp = [...]: the key "pd.kp"
                for gain, values in value.items():
                    if f"{key}.{gain}" in data or f"{key}.{gain}" in out:
                        fail(f'is given twice (as "{key}.{gain}" and in [grid.{key}]); give each gain axis once',
                             key=f'"{key}.{gain}"')
                    out[f"{key}.{gain}"] = values
            else:
                out[key] = value
        for key in list(out):
            if key in cls.model_fields:
                continue
            if not GAIN_KEY.match(key):
                fail(f"unknown key; expected one of: {', '.join(cls.model_fields)}, or a gain axis "
                     '"<controller>.<gain>" = [values]', key=key if "." not in key else f'"{key}"')
            out[key] = gain_axis(key, out[key])
        return out

    def gains(self) -> tuple[tuple[str, tuple[Any, ...]], ...]:
        """The gain axes, ``(key, values)`` in file order."""
        return tuple((k, v) for k, v in (self.model_extra or {}).items())

    n_r: Optional[Axis(lambda v: check_number(v, ge=0, le=10.0), "mismatch weights")] = Field(
        None, description="mismatch weights of eq. 29 (replace a base file's [mismatch])")
    seeds: Optional[Annotated[Axis(check_seed, "seeds"), BeforeValidator(_seeds)]] = Field(
        None, description="a count (seeds 0..count-1) or a list of seeds; one draw per (n_r, seed) (default [0])")
    gear_ratios: Optional[Gears] = Field(None, description="K_r on every joint, J_m fixed (planar arms only)")

    @model_validator(mode="after")
    def _seeds_need_weights(self) -> "Grid":
        if self.seeds is not None and self.n_r is None:
            fail("seeds choose mismatch draws; give grid.n_r too", key="seeds")
        return self


def _plants(value: Any) -> Any:
    non_empty(value, "a non-empty array of tables ([[plants]] with a name each)", most=MAX_PLANTS, of="entries")
    names = []
    for i, entry in enumerate(value):
        if isinstance(entry, dict) and "name" not in entry:
            fail("missing; each plant needs a name (the table's plant column)", key=f"[{i}].name")
        name = entry.get("name") if isinstance(entry, dict) else None
        if isinstance(name, str) and name in names:
            fail(f"{name!r} is used twice; each plant needs its own name", key=f"[{i}].name")
        names.append(name)
    return value


class SweepFile(Section):
    """A sweep: base experiment files and the axes to vary (``jointlab sweep``)."""

    name: Name = Field(description="the sweep's name")
    description: Text = Field("", description="one line")
    experiments: Annotated[tuple[FilePath(what="a path to an experiment file", missing="experiment file"), ...],
                           BeforeValidator(lambda v: v if isinstance(v, (list, tuple)) and v else fail(
                               f"expected a non-empty list of experiment files, got {shown(v)}"))] = Field(
        description="base experiment files, relative to the sweep file")
    controllers: Optional[Strings(what="controller names")] = Field(
        None, description="labels of the base files' [[controllers]] (default all)")
    duration: Optional[Number(gt=0, le=MAX_DURATION, unit="s")] = Field(None, description="replaces each base file's [s]")
    tolerance: Number(gt=0, unit="rad") = Field(1e-2, description='a run "missed" when its final |e| exceeds it [rad]')
    per_link: Flag = Field(False, description="mismatch draws per link and kind (else per kind)")
    grid: Grid = Field(default_factory=Grid, description="the axes")
    plant: Optional[PlantValue] = Field(None, description="one plant for every run (replaces the base files')")
    plants: Optional[Annotated[tuple[PlantEntry, ...], BeforeValidator(_plants)]] = Field(
        None, description="a plant axis: named [plant] tables")

    @model_validator(mode="after")
    def _relations(self) -> "SweepFile":
        if self.plant is not None and self.plants is not None:
            fail("give either [plant] (one plant for every run) or [[plants]] (a plant axis), not both", key="plants")
        if self.controllers is not None:
            for i, label in enumerate(self.controllers):
                if self.controllers.count(label) > 1:
                    fail(f"{label!r} is given twice", key=f"controllers[{i}]")
        return self


# ---- calibration ----------------------------------------------------------------------------------
class Excitation(Section):
    """The Fourier excitation and the limits it must respect."""

    base_frequency: Number(gt=0, le=100.0, unit="Hz") = Field(description="[Hz]")
    harmonics: Whole(1, 50) = Field(5, description="harmonics of the base frequency")
    periods: Whole(1, 1000) = Field(2, description="base periods run (at most 1000 s in all)")
    seed: Seed = Field(0, description="seed of the coefficients")
    center: Optional[Vector(unit="rad")] = Field(None, description="[rad] (default 0)")
    amplitude: Vector(ge=0, scalar=True, unit="rad") = Field(description="[rad]")
    max_speed: Vector(gt=0, scalar=True, unit="rad/s") = Field(description="[rad/s]")
    max_acceleration: Vector(gt=0, scalar=True, unit="rad/s²") = Field(description="[rad/s²]")
    max_motor_torque: Vector(gt=0, scalar=True, unit="N·m") = Field(description="[N·m]")

    @model_validator(mode="after")
    def _length(self) -> "Excitation":
        duration = self.periods / self.base_frequency
        if duration > 1000.0:
            fail(f"{self.periods} periods of {1 / self.base_frequency:g} s is {duration:g} s; expected at most 1000 s",
                 key="periods")
        return self


class Identification(Section):
    """The identification's options."""

    lengths: Optional[Vector(gt=0, scalar=True, unit="m")] = Field(
        None, description="known link lengths [m] (default the plant's; not with a [robot])")
    samples: Whole(10, 100_000) = Field(100, description="random samples of the base-parameter basis")
    seed: Seed = Field(0, description="seed of those samples")


class Noise(Section):
    """The measurement model of the calibration's data (:class:`jointlab.studies.identify.NoiseModel`)."""

    std: Number(ge=0, le=1.0, unit="rad", expected="a standard deviation >= 0 rad (at most 1 rad)") = Field(
        0.0, description="Gaussian noise on q [rad]")
    counts_per_rev: Whole(0, 2**40, expected="a whole number >= 0 (0: no quantization)") = Field(
        0, description="encoder counts per revolution (0: none)")
    window: Number(gt=0, le=1000.0, unit="s") = Field(0.1, description="Savitzky-Golay window [s]")
    polyorder: Whole(2, 10) = Field(5, description="its polynomial order")
    seed: Seed = Field(0, description="the noise's seed")


class Output(Section):
    """Where the calibrated URDF goes."""

    urdf: Optional[FilePath(must_exist=False, suffix=".urdf", what="a path")] = Field(
        None, description="the calibrated URDF, relative to the file (inside --out)")


class NoiseStudy(Section):
    """The noise study: identification repeated over noise levels."""

    std: Annotated[tuple, BeforeValidator(lambda v: _list(v, lambda x: check_number(x, gt=0, le=1.0),
                                                             "a list of standard deviations [rad]"))] = Field(
        (), description="noise levels [rad], each > 0 and <= 1")
    counts_per_rev: Annotated[tuple, BeforeValidator(lambda v: _list(v, lambda x: check_whole(x, 16, 2**40),
                                                                        "a list of whole numbers"))] = Field(
        (), description="encoder resolutions, each 16 to 2**40")
    experiment: Optional[FilePath(what="a path")] = Field(None, description="the experiment the study reruns")
    controller: Text = Field("fbl", description="its controller")


def _list(value: Any, check, what: str) -> tuple:
    if not isinstance(value, (list, tuple)):
        fail(f"expected {what}, got {shown(value)}")
    return each(value, check)


class Payoff(Section):
    """Experiments rerun with the nominal, the mismatched and the calibrated model:
    ``name = [nominal, mismatched, calibrated]`` files, and the controllers to compare."""

    OPEN = True
    controllers: Strings(what="controller names") = Field(("fbl", "pp_dr"), description="the controllers compared")

    @model_validator(mode="after")
    def _triples(self, info: ValidationInfo) -> "Payoff":
        for key, value in (self.model_extra or {}).items():
            at(key, check_name, key)
            if not isinstance(value, list) or len(value) != 3:
                fail(f"expected [nominal, mismatched, calibrated] experiment files, got {shown(value)}", key=key)
            each(value, lambda item: resolve_path(item, info, must_exist=True, what="a path"), where=key)
        return self

    def triples(self, base) -> tuple:
        """(name, (nominal, mismatched, calibrated) paths) per entry, relative to the folder ``base``."""
        return tuple((key, tuple(resolve_path(v, {"base": base}, must_exist=True) for v in value))
                     for key, value in (self.model_extra or {}).items())


class CalibrationFile(Section):
    """A calibration: excite the arm, identify its parameters, write a calibrated URDF
    (``jointlab calibrate``)."""

    name: Name = Field(description="the calibration's name")
    description: Text = Field("", description="one line")
    arm: Optional[Arm] = Field(None, description="a planar plant by its parameters")
    robot: Optional[Robot] = Field(None, description="any serial arm by its model files (instead of [arm])")
    mismatch: Optional[Mismatch] = Field(None, description="the model one starts from")
    excitation: Excitation = Field(description="the excitation")
    controller: Controller = Field(description="the tracking controller and its gains")
    identification: Identification = Field(default_factory=Identification, description="identification options")
    noise: Noise = Field(default_factory=Noise, description="the sensor model")
    output: Output = Field(default_factory=Output, description="where the calibrated URDF goes")
    noise_study: NoiseStudy = Field(default_factory=NoiseStudy, description="the noise study (--noise-study)")
    payoff: Payoff = Field(default_factory=Payoff, description="the payoff experiments (--payoff)")

    @model_validator(mode="before")
    @classmethod
    def _relations(cls, data: Any) -> Any:
        if isinstance(data, dict) and "robot" in data:
            if "arm" in data:
                fail("give either [arm] (a planar arm) or [robot] (model files), not both", key="robot")
            if isinstance(data.get("identification"), dict) and "lengths" in data["identification"]:
                fail("a [robot] takes its kinematics from robot.urdf; remove lengths", key="identification.lengths")
        return data


# ---- tune -----------------------------------------------------------------------------------------
class Step(Section):
    """The step the LQR weights are tuned on."""

    q_start: Optional[Vector(unit="rad")] = Field(None, description="[rad] (default 0)")
    size: Vector(scalar=True, unit="rad") = Field(description="the step per joint [rad], nonzero")

    @model_validator(mode="after")
    def _nonzero(self) -> "Step":
        for i, s in enumerate(self.size):
            if s == 0:
                fail(f"expected a nonzero step [rad], got {s!r}", key=f"size[{i}]")
        return self


class Spec(Section):
    """What the step response must meet."""

    settling_time: Number(gt=0, le=100.0, unit="s") = Field(description="[s]")
    band: Number(gt=0, le=0.5) = Field(0.02, description="settling band, a fraction of the step")
    overshoot: Number(ge=0, le=10.0) = Field(description="a fraction of the step")
    peak_motor_torque: Vector(gt=0, scalar=True, unit="N·m") = Field(description="on u = τ_m − d [N·m]")


class Search(Section):
    """The search box of the weights."""

    scale_min: Number(gt=0) = Field(1e-3, description="smallest scale of Bryson's weights")
    scale_max: Number(gt=0) = Field(1e4, description="largest scale")
    grid: Whole(2, 200) = Field(29, description="grid points per scale")
    horizon: Optional[Number(gt=0, le=100.0, unit="s")] = Field(None, description="[s] (default max(2, 3·settling_time))")
    refine: Flag = Field(True, description="refine the best grid point")

    @model_validator(mode="after")
    def _box(self) -> "Search":
        if self.scale_min >= self.scale_max:
            fail(f"expected 0 < scale_min < scale_max, got {self.scale_min!r}, {self.scale_max!r}", key="scale_max")
        return self


class Verify(Section):
    """The check on the plant."""

    duration: Optional[Number(gt=0, le=100.0, unit="s")] = Field(None, description="[s] (default the horizon; >= settling_time)")
    disturbance_rejection: Flag = Field(True, description="LQR with its d̂ term")


class TuneFile(Section):
    """LQR weights from a step specification (``jointlab tune``)."""

    name: Name = Field(description="the tuning's name")
    description: Text = Field("", description="one line")
    arm: Optional[Arm] = Field(None, description="a planar arm (default the report's 2R)")
    step: Step = Field(description="the step")
    spec: Spec = Field(description="the specification")
    search: Search = Field(default_factory=Search, description="the search box")
    verify: Verify = Field(default_factory=Verify, description="the plant check")


#: Every file kind: name -> (model, what reads it, where the shipped ones are).
KINDS = {
    "experiment": (ExperimentFile, "jointlab run, reproduce, video; jointlab.api.load",
                   "the other experiments/*.toml, examples/user_ct.toml"),
    "sweep": (SweepFile, "jointlab sweep", "experiments/*_sweep.toml, experiments/realism_ladder.toml, examples/user_ct_sweep.toml"),
    "calibration": (CalibrationFile, "jointlab calibrate", "experiments/calibrate_*.toml"),
    "tune": (TuneFile, "jointlab tune", "experiments/tune_lqr.toml"),
    "boundaries": (BoundariesFile, "jointlab boundaries", "experiments/boundaries.toml"),
}

#: The benchmark files (experiments/bench/): each is an experiment or a sweep file, read by the
#: same schema (``jointlab bench`` runs them with ``jointlab run`` and ``jointlab sweep``).
BENCH = {"run_*.toml": "experiment", "sweep_*.toml": "sweep"}


def kind_of(document: dict) -> str:
    """The kind of a parsed TOML document, by the keys only its kind has."""
    if "experiments" in document:
        return "sweep"
    if "excitation" in document:
        return "calibration"
    if "spec" in document or "step" in document:
        return "tune"
    if "rows" in document:
        return "boundaries"
    return "experiment"

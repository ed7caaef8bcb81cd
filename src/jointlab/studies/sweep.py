"""Parameter sweeps: a grid over experiments, plants, controllers, mismatch draws and gear ratios.

A sweep file (TOML) names base experiment files and the axes to vary::

    name = "robustness"
    description = "..."
    experiments = ["regulation.toml", "tracking_mismatch.toml"]  # relative to this file
    controllers = ["fbl", "pd", "pp"]   # labels of the base files' [[controllers]]; default: all
    duration = 2.0                      # optional: replaces each base file's [s]
    tolerance = 0.01                    # a run "missed" when its final |e| > tolerance [rad]
    per_link = false                    # mismatch draw: one k per kind (eq. 29) or per link
    [grid]
    n_r = [0.0, 0.1, 0.2]               # mismatch weight of eq. 29 (replaces a base [mismatch])
    seeds = 20                          # or a list of seeds; one draw per (n_r, seed)
    gear_ratios = { min = 1.0, max = 100.0, count = 13, spacing = "log" }   # or a list
    "pd.kp" = [200.0, 500.0, 1000.0]    # a gain axis: "<controller>.<gain>" = [values]
    [[plants]]                          # optional: a plant axis (else [plant], or each base file's own)
    name = "ideal"
    [[plants]]
    name = "limits"
    preset = "realistic"                # jointlab.plant.presets, resolved for each experiment's arm
    preset_keys = ["torque_limit", "speed_limit"]

One run is (experiment, plant, controller, gains, K_r, n_r, seed). A gain axis ``"<c>.<g>"``
varies gain ``g`` of the controller labelled ``c`` (or of every controller of type ``c``) and
multiplies only that controller's runs; several are crossed with each other, and the table has one
column per swept key, named as its key (NaN on the rows of other controllers). With ``gear_ratios`` the plant and the
controller's model both get K_r on every joint with J_m fixed (armature K_r²·J_m), so the motor
and the link are the same and only the transmission changes. Base files may be planar ``[arm]``
or ``[robot]`` experiments (the 2R and the 7R in one sweep: the table has columns for the largest
arm, NaN beyond a smaller arm's joints); gear ratios are swept on planar arms only. Runs are
ordered by their coordinates (experiment, plant and controller in file order, then the gain axes in
file order with their values ascending (file order for values that are not numbers), then K_r,
n_r, seed ascending), numbered,
and cut into chunks of consecutive runs; a chunk is one unit of work for an executor, written as
``DIR/chunks/chunk-NNNNN.csv`` atomically when it is done, so an interrupted sweep keeps every
finished chunk and ``--resume`` runs only the others. Each run's numbers depend only on its
coordinates (the batch is bit-identical per simulation), so the table is the same whatever the
chunk size, the number of workers or the executor. At the end the chunks are concatenated into
``DIR/results.csv`` (and ``DIR/results.parquet`` when pyarrow is importable).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from jointlab.plant.options import PlantOptions
from jointlab.plant.presets import plant_options
from jointlab.checks import is_number
from jointlab.errors import ConfigError, ModelError
from jointlab.experiments.files import Experiment, Mismatch, load_experiment
from jointlab.io.validate import read_toml
from jointlab.schema.core import validate
from jointlab.schema.kinds import MAX_AXIS, MAX_PLANTS, GearRange, Grid, SweepFile  # noqa: F401 - the sweep's bounds
from jointlab.schema.sections import check_horizon

#: A sweep with more runs than this needs ``--yes`` (about 3 h of 2 s runs on 2 cores).
MAX_RUNS_WITHOUT_YES = 100_000
#: No sweep may have more runs than this.
MAX_RUNS = 100_000_000
#: The most runs per chunk when --chunk-size is not given (:func:`auto_chunk_size`).
DEFAULT_CHUNK_SIZE = 64
#: Default tolerance on the final |e| for "missed" [rad].
DEFAULT_TOLERANCE = 1e-2

TOP_KEYS = tuple(SweepFile.model_fields)
GRID_KEYS = tuple(Grid.model_fields)
GEAR_KEYS = tuple(GearRange.model_fields)
#: The plant name of the table's rows when the sweep has no [[plants]] (each base file's own
#: [plant], or the sweep's [plant]).
BASE_PLANT = "base"
#: [plant] keys whose chain uses the plant model's own gear, so that they cannot follow a gear grid.
GEAR_BOUND_KEYS = ("encoder_counts", "speed_limit", "joint_stiffness")


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file.

    Attributes:
        experiments: the base experiments, in file order (planar [arm] or [robot] files), with the
            sweep's ``[plant]`` in place of theirs when it has one.
        controllers: per experiment, the controller labels swept (file order).
        n_r: mismatch weights, or None to keep each base file's own [mismatch] (or none).
        seeds: mismatch seeds (with n_r), or None.
        gear_ratios: K_r values applied to every joint (J_m fixed), or None for the base arm's.
        duration: horizon replacing the base files' [s], or None.
        tolerance: final |e| above which a run "missed" [rad].
        per_link: one mismatch draw per link and kind instead of per kind.
        fingerprint: SHA-256 of the sweep and its base files, to refuse resuming another sweep.
        plants: names of the plant axis (``[[plants]]``), or (:data:`BASE_PLANT`,).
        plant_options: per experiment, the options of each plant (same order as ``plants``).
        gain_axes: the gain axes, ``(key, values)`` in file order (``key`` is ``"<controller>.<gain>"``,
            a column of the table; numbers sorted ascending).
        gain_map: per experiment, per label of ``controllers``, the indices in ``gain_axes`` of the
            axes that vary its gains (its runs are crossed with them alone).
    """

    name: str
    description: str
    experiments: tuple[Experiment, ...]
    controllers: tuple[tuple[str, ...], ...]
    n_r: tuple[float, ...] | None
    seeds: tuple[int, ...] | None
    gear_ratios: tuple[float, ...] | None
    duration: float | None
    tolerance: float
    per_link: bool
    fingerprint: str
    source: Path | None = None
    plants: tuple[str, ...] = (BASE_PLANT,)
    plant_options: tuple[tuple[PlantOptions, ...], ...] = ()
    gain_axes: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    gain_map: tuple[tuple[tuple[int, ...], ...], ...] = ()

    def __post_init__(self) -> None:
        if not self.plant_options:
            object.__setattr__(self, "plant_options", tuple((e.plant,) for e in self.experiments))
        if not self.gain_map:
            object.__setattr__(self, "gain_map", tuple(tuple(() for _ in labels) for labels in self.controllers))

    @property
    def gain_keys(self) -> tuple[str, ...]:
        """The gain axes' keys (the table's gain columns, after ``seed``)."""
        return tuple(k for k, _ in self.gain_axes)

    @property
    def columns(self) -> list[str]:
        """The results table's columns."""
        return columns(self.n, self.gain_keys)

    def gain_field(self, key: str) -> str:
        """The gain (a field of the controller's Gains) that the axis ``key`` varies."""
        return key.rpartition(".")[2]

    def _gain_sizes(self, e: int, c: int) -> list[int]:
        return [len(self.gain_axes[a][1]) for a in self.gain_map[e][c]]

    def _per_controller(self, e: int) -> list[int]:
        """Runs of each controller of experiment ``e`` on one plant."""
        g, r, s = self._axes()
        base = len(g) * len(r) * len(s)
        return [base * int(np.prod(self._gain_sizes(e, c), dtype=np.int64)) for c in range(len(self.controllers[e]))]

    @property
    def n(self) -> int:
        """The largest arm's joint count (the table's rms_e columns)."""
        return max(e.n for e in self.experiments)

    def _axes(self) -> tuple[tuple[Any, ...], tuple[Any, ...], tuple[Any, ...]]:
        return (self.gear_ratios or (None,), self.n_r or (None,), self.seeds or (None,))

    def _per_experiment(self) -> list[int]:
        return [len(self.plants) * sum(self._per_controller(e)) for e in range(len(self.controllers))]

    @property
    def total(self) -> int:
        """Number of runs."""
        return sum(self._per_experiment())

    def run(self, index: int) -> "RunSpec":
        """The run numbered ``index`` in coordinate order (mixed radix, no list built)."""
        if not 0 <= index < self.total:
            raise IndexError(index)
        gears, nrs, seeds = self._axes()
        i = index
        for e, count in enumerate(self._per_experiment()):
            if i < count:
                break
            i -= count
        sizes = self._per_controller(e)
        p, i = divmod(i, sum(sizes))
        for c, count in enumerate(sizes):
            if i < count:
                break
            i -= count
        i, s = divmod(i, len(seeds))
        i, r = divmod(i, len(nrs))
        i, g = divmod(i, len(gears))
        picked = []
        for a in reversed(self.gain_map[e][c]):  # the first axis varies slowest
            key, values = self.gain_axes[a]
            i, v = divmod(i, len(values))
            picked.append((key, values[v]))
        return RunSpec(index, e, self.controllers[e][c], gears[g], nrs[r], seeds[s], p, tuple(reversed(picked)))


@dataclass(frozen=True)
class RunSpec:
    """One run's coordinates; ``experiment`` indexes :attr:`Sweep.experiments`, ``plant``
    :attr:`Sweep.plants`; None: not swept; ``gains``: the swept gains of its controller as
    ``(key, value)`` pairs."""

    index: int
    experiment: int
    controller: str
    gear: float | None
    n_r: float | None
    seed: int | None
    plant: int = 0
    gains: tuple[tuple[str, Any], ...] = ()


# --- parsing ----------------------------------------------------------------------------------
def parse_sweep(data: Mapping[str, Any], *, source: Path | None = None, fingerprint: str = "") -> Sweep:
    """Validate a parsed sweep document through the schema (:class:`jointlab.schema.kinds.SweepFile`);
    base experiment files are loaded relative to ``source``, and every (experiment, plant) pair's
    horizon is checked against that plant's control period."""
    base = source.parent if source is not None else None
    doc = validate(SweepFile, data, base=base)
    exps: list[Experiment] = []
    for i, path in enumerate(doc.experiments):
        try:
            exp = load_experiment(path)
        except ConfigError as exc:
            raise ConfigError(f"experiments[{i}]: {exc}") from None
        if exp.controller_model is not None:
            raise ConfigError(f"experiments[{i}]: {path.name} names a controller_model file; sweeps draw the "
                              "controller's model from [mismatch] or the grid")
        if exp.name in (e.name for e in exps):
            raise ConfigError(f"experiments[{i}]: experiment name {exp.name!r} is used twice")
        exps.append(exp)
    if doc.plant is not None:  # the sweep's [plant] (a table or a preset) replaces the base files' own
        exps = [dataclasses.replace(e, plant=_plant_of(data["plant"], e, "plant")) for e in exps]
    plant_names: tuple[str, ...] = (BASE_PLANT,)
    options = tuple((e.plant,) for e in exps)
    if doc.plants is not None:
        plant_names = tuple(p.name for p in doc.plants)
        tables = [{k: v for k, v in entry.items() if k != "name"} for entry in data["plants"]]
        options = tuple(tuple(_plant_of(t, e, f"plants[{i}]") for i, t in enumerate(tables)) for e in exps)

    labels = tuple(tuple(c.label for c in e.controllers) for e in exps)
    if doc.controllers is not None:
        known = {c.label for e in exps for c in e.controllers}
        for i, label in enumerate(doc.controllers):
            if label not in known:
                raise ConfigError(f"controllers[{i}]: unknown controller {label!r}; the base files have: {', '.join(sorted(known))}")
        labels = tuple(tuple(c.label for c in e.controllers if c.label in doc.controllers) for e in exps)
    for e, per_plant in zip(exps, options):  # each run's horizon against its plant's control period
        for p, o in enumerate(per_plant):
            where = "duration" if doc.duration is not None else f"plants[{p}].control_period" if doc.plants else "plant.control_period"
            try:
                check_horizon(doc.duration if doc.duration is not None else e.duration, o.control_period, where=where)
            except ConfigError as exc:
                raise ConfigError(f"{exc} (on {e.name})") from None

    grid = doc.grid
    n_r, gears = grid.n_r, grid.gear_ratios
    seeds = grid.seeds if grid.seeds is not None else ((0,) if n_r is not None else None)
    if isinstance(gears, GearRange):
        gears = gears.values()
    if gears is not None:
        for e in exps:
            if e.arm is None:
                raise ConfigError(f"grid.gear_ratios: {e.name} is a [robot] (model files); gear ratios are swept on planar [arm] experiments only")
        for e, per_plant in zip(exps, options):
            for name, o in zip(plant_names, per_plant):
                bound = [k for k in GEAR_BOUND_KEYS if getattr(o, k) is not None]
                if bound:
                    raise ConfigError(f"grid.gear_ratios: plant {name!r} of {e.name} has {', '.join(bound)}, which "
                                      "read the plant model's own gear; sweep gear ratios on plants without them")
        for e in exps:
            for g in gears:
                try:
                    e.arm.replace(gear_ratios=(g,) * e.n)
                except ConfigError as exc:
                    raise ConfigError(f"grid.gear_ratios: K_r = {g!r} on {e.name}: {exc}") from None

    gain_axes, gain_map = _gain_axes(grid.gains(), exps, labels, options)
    sweep = Sweep(doc.name, doc.description, tuple(exps), labels, n_r, seeds, gears, doc.duration, doc.tolerance, doc.per_link,
                  fingerprint, source, plant_names, options, gain_axes, gain_map)
    if sweep.total > MAX_RUNS:
        raise ConfigError(f"grid: the sweep has {sweep.total} runs; at most {MAX_RUNS} are allowed")
    if sweep.total == 0:
        raise ConfigError("controllers: no base file has any of the listed controllers")
    return sweep


def _numbers_only(values: tuple[Any, ...]) -> bool:
    return all(is_number(v) for v in values)


def _gain_axes(axes: tuple[tuple[str, tuple[Any, ...]], ...], exps: list[Experiment], labels: tuple[tuple[str, ...], ...],
               options: tuple[tuple[PlantOptions, ...], ...]):
    """Each gain axis resolved to the controllers it varies and its values checked by their Gains
    and constructor (on each experiment's own controller model); -> (axes, map) for :class:`Sweep`.

    ``"<c>.<g>"`` names a label ``c`` of the swept controllers if there is one, else every swept
    controller whose type is ``c`` (as written, or the class's name). A ConfigError of the
    controller's Gains or constructor is the file's error; any other failure of a design at one
    value is left to that run (``build_error``)."""
    if not axes:
        return (), ()
    from dataclasses import fields

    from jointlab.control import controller_class, make_controller
    from jointlab.experiments.models import controller_model
    from jointlab.usercode import USER_ERRORS, is_user_class

    specs = [{c.label: c for c in e.controllers} for e in exps]
    swept = [(e, label) for e, ls in enumerate(labels) for label in ls]
    classes: dict[tuple[int, str], type] = {}

    def cls_of(e: int, label: str) -> type:
        if (e, label) not in classes:
            spec = specs[e][label]
            classes[e, label] = controller_class(spec.type, where=f"{exps[e].name}: {label}.type")
        return classes[e, label]

    models: dict[int, Any] = {}
    gain_map = [[[] for _ in ls] for ls in labels]
    owner: dict[tuple[int, str, str], str] = {}  # (experiment, label, gain) -> the key that sweeps it
    out = []
    for a, (key, values) in enumerate(axes):
        where = f'grid."{key}"'
        name, _, gain = key.rpartition(".")
        hits = [(e, label) for e, label in swept if label == name]
        if not hits:
            hits = [(e, label) for e, label in swept if str(specs[e][label].type) == name or cls_of(e, label).name == name]
        if not hits:
            known = sorted({label for _, label in swept} | {str(specs[e][label].type) for e, label in swept})
            raise ConfigError(f"{where}: unknown controller {name!r}; expected a label or type of the sweep's controllers: "
                              f"{', '.join(known)}")
        for e, label in hits:
            cls = cls_of(e, label)
            names = [f.name for f in fields(cls.gains_type)]
            if gain not in names:
                raise ConfigError(f"{where}: unknown gain {gain!r} of {label} ({cls.gains_type.__name__}); expected one of: "
                                  f"{', '.join(names) if names else 'no gains'}")
            if (e, label, gain) in owner:
                raise ConfigError(f"{where}: the gain {gain} of {label} is already swept by grid.\"{owner[e, label, gain]}\"")
            owner[e, label, gain] = key
            spec = specs[e][label]
            if e not in models:
                models[e] = controller_model(exps[e])
            for i, value in enumerate(values):
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        make_controller(spec.type, {**spec.gains, gain: value}, models[e],
                                        dt=options[e][0].control_period, where=label)
                except ConfigError as exc:
                    text = str(exc)
                    for prefix in (f"{label}: ", f"{label}.{gain}: ", f"{cls.name}.{gain}: ", f"{label}.{gain}: "):
                        text = text.removeprefix(prefix)
                    raise ConfigError(f"{where}[{i}]: {text} ({label} on {exps[e].name})") from None
                except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError):
                    continue  # a design that fails at this value: that run's build_error
                except USER_ERRORS:
                    if not is_user_class(cls):
                        raise
                    continue  # a user's constructor that raises: that run's user_code_error
            c = labels[e].index(label)
            gain_map[e][c].append(a)
        out.append((key, tuple(sorted(values)) if _numbers_only(values) else values))
    return tuple(out), tuple(tuple(tuple(m) for m in per) for per in gain_map)


def gain_cell(value: Any) -> Any:
    """A gain value as a cell of the table: a number as a float, anything else (a per-joint list,
    poles, a string) as its JSON text, CSV-quoted."""
    if is_number(value):
        return float(value)
    text = gain_text(value)
    return '"' + text.replace('"', '""') + '"'


def gain_text(value: Any) -> str:
    """A gain value as text (what :func:`read_results` gives back for a cell that is not a number)."""
    if is_number(value):
        return f"{float(value):g}"
    return json.dumps(value)


def _plant_of(value: Any, exp: Experiment, where: str) -> PlantOptions:
    """``value`` (a [plant] table or preset name) as options for ``exp``'s arm, lengths checked."""
    try:
        return plant_options(value, arm=exp.arm, mjcf=exp.robot.mjcf if exp.robot is not None else None,
                             n=exp.n, where=where)
    except ConfigError as exc:
        raise ConfigError(f"{exc} (on {exp.name})") from None


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and its base experiment files."""
    path = Path(path)
    data, raw = read_toml(path, "sweep")
    try:
        sweep = parse_sweep(data, source=path)
    except (ConfigError, ModelError) as exc:
        raise ConfigError(f"{path.name}: {exc}") from None
    digest = hashlib.sha256(raw)
    for exp in sweep.experiments:
        digest.update(exp.source.read_bytes())
        if exp.robot is not None:  # the model files are part of the runs
            digest.update(exp.robot.mjcf.read_bytes())
            digest.update(exp.robot.urdf.read_bytes())
    return dataclasses.replace(sweep, fingerprint=digest.hexdigest())


# --- one chunk of runs --------------------------------------------------------------------------
def columns(n: int, gain_keys: tuple[str, ...] = ()) -> list[str]:
    """The results table's columns, in order, for an n-joint arm and the sweep's gain axes."""
    return (
        ["run", "experiment", "plant", "controller", "type", "gear", "n_r", "seed"]
        + list(gain_keys)
        + [f"rms_e{i + 1}" for i in range(n)]
        + ["rms_e", "max_error", "final_error", "settling_time", "effort", "peak_torque", "peak_motor_speed",
           "saturated", "complete", "diverged", "missed", "failure", "fail_time"]
    )


@dataclass(frozen=True)
class ChunkTask:
    """Work for one executor call: runs [start, stop) of ``sweep``; ``nthread`` of the batch."""

    sweep: Sweep
    chunk: int
    start: int
    stop: int
    nthread: int = 1


def _arm_of(sweep: Sweep, exp: Experiment, gear: float | None):
    return exp.arm if gear is None else exp.arm.replace(gear_ratios=(gear,) * exp.n)


def _model_experiment(sweep: Sweep, exp: Experiment, run: RunSpec) -> Experiment:
    """``exp`` as this run's controller side sees it: its gear ratios, and the run's mismatch
    (the grid's ``n_r`` and seed when the sweep has them, else the file's ``[mismatch]``)."""
    mismatch = exp.mismatch if run.n_r is None else Mismatch(run.n_r, run.seed, sweep.per_link)
    return dataclasses.replace(exp, arm=_arm_of(sweep, exp, run.gear), mismatch=mismatch)


def _coordinates(sweep: Sweep, exp: Experiment, run: RunSpec, ctype: str, gears: tuple[float, ...]) -> dict[str, Any]:
    """The run's coordinates; ``gears`` is the plant's K_r per joint (the column holds it when all
    joints share it, NaN otherwise, or the grid's K_r)."""
    gear = run.gear if run.gear is not None else (gears[0] if len(set(gears)) == 1 else float("nan"))
    if run.n_r is not None:
        n_r, seed = run.n_r, run.seed
    elif exp.mismatch is not None:
        n_r, seed = exp.mismatch.n_r, exp.mismatch.seed
    else:
        n_r, seed = 0.0, -1
    mine = dict(run.gains)
    return {"run": run.index, "experiment": exp.name, "plant": sweep.plants[run.plant], "controller": run.controller,
            "type": ctype, "gear": float(gear), "n_r": float(n_r), "seed": int(seed),
            **{key: gain_cell(mine[key]) if key in mine else float("nan") for key in sweep.gain_keys}}


def _row(coords: dict[str, Any], summary, n: int, tolerance: float) -> dict[str, Any]:
    row = dict(coords)
    nan = float("nan")
    row.update({f"rms_e{i + 1}": nan for i in range(n)})  # beyond a smaller arm's joints: NaN
    if summary is None:  # the controller could not be built for this grid point
        row.update(rms_e=nan, max_error=nan, final_error=nan, settling_time=nan, effort=nan, peak_torque=nan,
                   peak_motor_speed=nan, saturated=nan, complete=False, diverged=False, missed=True,
                   failure="build_error", fail_time=nan)
        return row
    m = summary.metrics
    row.update({f"rms_e{i + 1}": v for i, v in enumerate(m.rms_error)})
    complete = summary.complete
    row.update(
        rms_e=float(np.sqrt(np.sum(np.square(m.rms_error)))),
        max_error=m.max_error,
        final_error=m.final_error,
        settling_time=m.settling_time,
        effort=m.effort,
        peak_torque=m.peak_torque,
        peak_motor_speed=summary.peak_motor_speed,
        saturated=float(max(m.saturated)) if m.saturated else 0.0,
        complete=complete,
        diverged=not complete,
        missed=(not complete) or not (m.final_error <= tolerance),
        failure=m.failure if not complete else "",
        fail_time=summary.fail_time,
    )
    return row


#: A sweep row's ``failure`` when a user's controller code raised (its constructor or its law).
USER_CODE_FAILURE = "user_code_error"


def _say_user_failure(exc: BaseException, label: str, cls: type, runs: list[int], stage: str) -> None:
    """One summary line (and the user's frames) on stderr for runs whose user code failed."""
    from jointlab.errors import one_line
    from jointlab.usercode import controller_label, module_roots, user_code_error

    what = f"{stage} {controller_label(label, cls)}" if stage else f"the law of {controller_label(label, cls)}"
    err = user_code_error(exc, where=f"sweep runs {', '.join(map(str, runs[:10]))}{' …' if len(runs) > 10 else ''}",
                          what=what, roots=module_roots(cls.__module__))
    frames = "\n" + err.frames.rstrip("\n") if err.frames else ""
    print(f"jointlab: sweep: {one_line(str(err))}; marked failed ({USER_CODE_FAILURE}), the sweep goes on{frames}",
          file=sys.stderr, flush=True)


def _batch_guarded(simulate, plant, ctrls, coords, labels, reference, *, plant_fields=None, noise_keys=None, **options) -> list:
    """``simulate(plant, ctrls, reference, ..., keep="summaries").summaries()``, one summary per run;
    if a user's controller code raises, each controller class's runs are simulated again on their
    own, and the runs of a class whose code fails get None (the row says ``user_code_error``) while
    the others go on."""
    from jointlab.usercode import USER_ERRORS, is_user_class

    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):  # overflow: a classified stop
            return simulate(plant, ctrls, reference, plant_fields=plant_fields, noise_keys=noise_keys, keep="summaries",
                            **options).summaries()
    except USER_ERRORS:
        if not any(is_user_class(type(c)) for c in ctrls):
            raise
    out: list = [None] * len(ctrls)
    for cls in dict.fromkeys(type(c) for c in ctrls):
        idx = [i for i, c in enumerate(ctrls) if type(c) is cls]
        fields = None if plant_fields is None else {k: np.asarray(v)[idx] for k, v in plant_fields.items()}
        keys = None if noise_keys is None else [noise_keys[i] for i in idx]
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
                got = simulate(plant, [ctrls[i] for i in idx], reference, plant_fields=fields, noise_keys=keys, keep="summaries",
                               **options).summaries()
        except USER_ERRORS as exc:
            if not is_user_class(cls):
                raise
            _say_user_failure(exc, labels[idx[0]], cls, [coords[i]["run"] for i in idx], "")
            continue
        for i, summary in zip(idx, got):
            out[i] = summary
    return out


def run_chunk(task: ChunkTask) -> list[dict[str, Any]]:
    """Simulate runs [start, stop) of the sweep in batches (one per experiment and plant); one row per run.

    A controller that cannot be built at a grid point (a design that fails for that K_r or model)
    gives a row with ``failure = "build_error"`` and NaN metrics; the other runs go on.
    """
    from jointlab.sim import simulate
    from jointlab.control import controller_class, make_controller
    from jointlab.usercode import USER_ERRORS, is_user_class
    from jointlab.model.pinocchio_model import ControllerModel
    from jointlab.experiments.models import controller_model, plant as plant_of

    sweep = task.sweep
    runs = [sweep.run(i) for i in range(task.start, task.stop)]
    rows: dict[int, dict[str, Any]] = {}
    for e in sorted({r.experiment for r in runs}):
        base = sweep.experiments[e]
        specs = {c.label: c for c in base.controllers}
        models: dict[tuple, ControllerModel] = {}  # the controller's model does not depend on the plant
        for p in sorted({r.plant for r in runs if r.experiment == e}):
            exp = dataclasses.replace(base, plant=sweep.plant_options[e][p])
            plant = plant_of(exp)
            dt = plant.control_period
            plant_gears = tuple(float(g) for g in plant.model.actuator_gear[:, 0])
            ctrls, coords, gears, noise = [], [], [], []
            for run in (r for r in runs if r.experiment == e and r.plant == p):
                spec = specs[run.controller]
                coord = _coordinates(sweep, exp, run, spec.type, plant_gears)
                try:
                    key = (run.gear, run.n_r, run.seed)
                    if key not in models:
                        models[key] = controller_model(_model_experiment(sweep, exp, run))
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        gains = {**spec.gains, **{sweep.gain_field(k): v for k, v in run.gains}}
                        ctrl = make_controller(spec.type, gains, models[key], dt=dt, where=spec.label)
                except (ConfigError, ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError):
                    rows[run.index] = _row(coord, None, sweep.n, sweep.tolerance)
                    continue
                except USER_ERRORS as exc:  # a user's constructor or gains (anything, SystemExit included)
                    if not is_user_class(controller_class(spec.type)):
                        raise
                    _say_user_failure(exc, spec.label, controller_class(spec.type), [run.index], "building")
                    rows[run.index] = dict(_row(coord, None, sweep.n, sweep.tolerance), failure=USER_CODE_FAILURE)
                    continue
                ctrls.append(ctrl)
                coords.append(coord)
                gears.append(_arm_of(sweep, exp, run.gear))
                # the sensor noise's key: the run's mismatch draw (as its single run's, experiments/runner.py)
                noise.append(run.seed if run.n_r is not None else (exp.mismatch.seed if exp.mismatch is not None else None))
            if not ctrls:
                continue
            fields = None
            if sweep.gear_ratios is not None:
                gear = np.repeat(plant.model.actuator_gear[None], len(ctrls), axis=0)
                gear[:, :, 0] = [a.gear_ratios for a in gears]
                fields = {"actuator_gear": gear, "dof_armature": np.stack([a.armature for a in gears])}
            summaries = _batch_guarded(
                simulate, plant, ctrls, coords, [specs[c["controller"]].label for c in coords],
                exp.reference, duration=sweep.duration or exp.duration, q0=np.array(exp.q0),
                dq0=np.array(exp.dq0), plant_fields=fields, nthread=task.nthread, noise_keys=noise,
            )
            for coord, summary in zip(coords, summaries):
                rows[coord["run"]] = (_row(coord, summary, sweep.n, sweep.tolerance) if summary is not None else
                                      dict(_row(coord, None, sweep.n, sweep.tolerance), failure=USER_CODE_FAILURE))
    return [rows[i] for i in range(task.start, task.stop)]


# --- files ------------------------------------------------------------------------------------
def chunk_path(out: Path, chunk: int) -> Path:
    return out / "chunks" / f"chunk-{chunk:05d}.csv"


def chunk_count(total: int, size: int) -> int:
    return -(-total // size)


def chunk_bounds(sweep: Sweep, chunk: int, size: int) -> tuple[int, int]:
    return chunk * size, min(sweep.total, (chunk + 1) * size)


def chunk_is_complete(path: Path, header: str, rows: int) -> bool:
    """Whether a chunk file holds the expected header and number of rows (else it is redone)."""
    try:
        with open(path, encoding="utf-8") as fh:
            if fh.readline().rstrip("\n") != header:
                return False
            return sum(1 for line in fh if line.strip()) == rows
    except (OSError, UnicodeDecodeError):
        return False


def manifest(sweep: Sweep, chunk_size: int) -> dict[str, Any]:
    return {
        "sweep": sweep.name,
        "source": str(sweep.source) if sweep.source else None,
        "fingerprint": sweep.fingerprint,
        "runs": sweep.total,
        "chunk_size": chunk_size,
        "chunks": chunk_count(sweep.total, chunk_size),
        "columns": sweep.columns,
    }


def auto_chunk_size(total: int, workers: int, *, largest: int = DEFAULT_CHUNK_SIZE) -> int:
    """Runs per chunk for ``total`` runs on ``workers`` workers: the runs shared among the workers
    (one chunk each, so that no worker idles while another holds every run, and no more chunks
    than that: each chunk pays its own plant build and runs a smaller batch), and no chunk longer
    than ``largest`` (the progress bar and ``--resume`` keep their grain on large sweeps)."""
    workers = max(1, int(workers))
    return max(1, min(largest, -(-total // workers)))


def prepare_output(out: Path, sweep: Sweep, chunk_size: int | None, *, resume: bool, workers: int = 1) -> int:
    """Check or create ``out`` and its manifest ``sweep.json``; returns the chunk size to use
    (``chunk_size``, else :func:`auto_chunk_size` for ``workers``; a resumed sweep keeps its own)."""
    from jointlab.io.outputs import write_json

    path = out / "sweep.json"
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out: {str(out)!r} exists and is not a folder")
    if resume:
        if not path.is_file():
            raise ConfigError(f"--resume: {str(out)!r} has no sweep.json; nothing to resume")
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"--resume: cannot read {path}: {exc}") from None
        if old.get("fingerprint") != sweep.fingerprint:
            raise ConfigError(f"--resume: {str(out)!r} holds another sweep (or its files changed since); choose another --out")
        if chunk_size is not None and chunk_size != old.get("chunk_size"):
            raise ConfigError(f"--chunk-size: {str(out)!r} was started with chunks of {old.get('chunk_size')}, got {chunk_size}")
        return int(old["chunk_size"])
    if out.is_dir() and any(out.iterdir()):
        hint = "; pass --resume to finish it" if path.is_file() else ""
        raise ConfigError(f"--out: {str(out)!r} is not empty{hint}")
    size = chunk_size or auto_chunk_size(sweep.total, workers)
    try:
        (out / "chunks").mkdir(parents=True, exist_ok=True)
        write_json(path, manifest(sweep, size))
    except OSError as exc:
        raise ConfigError(f"--out: cannot write to {str(out)!r}: {exc.strerror}") from None
    return size


def write_chunk(out: Path, chunk: int, rows: list[dict[str, Any]], cols: list[str]) -> Path:
    from jointlab.io.outputs import atomic_write_text, table_csv

    ordered = [{k: r[k] for k in cols} for r in rows]
    return atomic_write_text(chunk_path(out, chunk), table_csv(ordered) if ordered else ",".join(cols) + "\n")


def concatenate(out: Path, sweep: Sweep, chunk_size: int) -> Path:
    """Join the chunk files, in order, into ``results.csv`` line by line (flat memory)."""
    from jointlab.io.outputs import atomic_target

    header = ",".join(sweep.columns)
    target = out / "results.csv"
    with atomic_target(target) as tmp, open(tmp, "w", encoding="utf-8") as dst:
        dst.write(header + "\n")
        for c in range(chunk_count(sweep.total, chunk_size)):
            with open(chunk_path(out, c), encoding="utf-8") as src:
                if src.readline().rstrip("\n") != header:
                    raise ConfigError(f"{chunk_path(out, c)}: unexpected header; delete it and rerun with --resume")
                for line in src:
                    dst.write(line)
    return target


def write_parquet(out: Path) -> Path | None:
    """``results.parquet`` beside ``results.csv`` when pyarrow is importable, else None."""
    try:
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq
    except ImportError:
        return None
    from jointlab.io.outputs import atomic_target

    table = pacsv.read_csv(out / "results.csv")
    target = out / "results.parquet"
    with atomic_target(target) as tmp:
        pq.write_table(table, tmp)
    return target


#: Columns of names, read as text whatever they look like (a plant may be named "1").
TEXT_COLUMNS = ("experiment", "plant", "controller", "type", "failure")


def read_results(path: str | Path) -> dict[str, list[Any]]:
    """A results.csv as columns: numbers as floats, ``true``/``false`` as bools, text kept (the
    name columns, :data:`TEXT_COLUMNS`, always as text)."""
    import csv

    with open(path, newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        cols: dict[str, list[Any]] = {k: [] for k in reader.fieldnames or []}
        for row in reader:
            for k, v in row.items():
                cols[k].append(v if k in TEXT_COLUMNS else _value(v))
    return cols


def _value(text: str) -> Any:
    if text in ("true", "false"):
        return text == "true"
    try:
        return float(text)
    except ValueError:
        return text


def failure_summary(cols: Mapping[str, list[Any]], sweep: Sweep) -> tuple[str, list[str]]:
    """What a sweep's table says of its failures: one line of the diverged and missed runs per
    controller (in file order, over every experiment and plant), and one warning per gain set
    (experiment, plant, controller and its swept gains, K_r) whose runs diverged in every draw."""
    labels = list(dict.fromkeys(cols["controller"]))
    diverged = [bool(v) for v in cols["diverged"]]
    missed = [bool(v) for v in cols["missed"]]
    parts = []
    for label in labels:
        rows = [i for i, c in enumerate(cols["controller"]) if c == label]
        div = sum(diverged[i] for i in rows)
        mis = sum(missed[i] for i in rows)
        parts.append(f"{label} {div}/{len(rows)} diverged, {mis}/{len(rows)} missed")
    line = f"{sweep.name}: " + ("; ".join(parts) if parts else "no runs") + f" (missed: diverged or final |e| > {sweep.tolerance:g} rad)"
    warnings_out = []
    if sweep.gain_axes:
        groups: dict[tuple, list[int]] = {}
        for i, c in enumerate(cols["controller"]):
            gains = tuple((k, cols[k][i]) for k in sweep.gain_keys
                          if not (isinstance(cols[k][i], float) and np.isnan(cols[k][i])))
            if gains:
                groups.setdefault((cols["experiment"][i], cols["plant"][i], c, gains, cols["gear"][i]), []).append(i)
        for (exp, plant, label, gains, gear), rows in groups.items():
            if all(diverged[i] for i in rows):
                on = exp if len(sweep.plants) == 1 else f"{exp}/{plant}"
                setting = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in gains)
                if sweep.gear_ratios is not None:
                    setting += f", K_r = {gear:g}"
                warnings_out.append(f"{label} with {setting} diverged in every draw ({len(rows)} of {len(rows)} runs) on {on}")
    return line, warnings_out


def pending_chunks(out: Path, sweep: Sweep, chunk_size: int) -> Iterator[int]:
    """Chunks whose file is missing or incomplete."""
    header = ",".join(sweep.columns)
    for c in range(chunk_count(sweep.total, chunk_size)):
        lo, hi = chunk_bounds(sweep, c, chunk_size)
        if not chunk_is_complete(chunk_path(out, c), header, hi - lo):
            yield c


def default_nthread(workers: int) -> int:
    """Batch threads per worker: the cores shared among the workers."""
    return max(1, (os.cpu_count() or 1) // max(1, workers))


# --- execution --------------------------------------------------------------------------------
#: Times a chunk is resubmitted after its worker died before the sweep gives up.
RETRIES = 3


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did: runs in the sweep, runs simulated now, chunks retried, files."""

    runs: int
    ran: int
    chunks_run: int
    retried: int
    wall_time: float
    results: Path
    parquet: Path | None


def check_size(sweep: Sweep, *, yes: bool) -> None:
    if sweep.total > MAX_RUNS_WITHOUT_YES and not yes:
        raise ConfigError(
            f"{sweep.name}: the sweep has {sweep.total} runs, more than {MAX_RUNS_WITHOUT_YES}; pass --yes to run it"
        )


def parse_executor(text: str) -> tuple[str, str | None]:
    """``local`` or ``dask://HOST:PORT`` -> (kind, scheduler address)."""
    if text == "local":
        return "local", None
    if text.startswith("dask://"):
        rest = text[len("dask://"):]
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ConfigError(f"--executor: expected dask://HOST:PORT, got {text!r}")
        return "dask", f"tcp://{host}:{port}"
    raise ConfigError(f"--executor: expected 'local' or 'dask://HOST:PORT', got {text!r}")


def _progress(total: int, done: int):
    import sys

    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="run", desc="sweep", disable=not sys.stderr.isatty(),
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} runs, {postfix} [{elapsed}<{remaining}, {rate_fmt}]",
                postfix=f"{total - done} left")


def _local(tasks: list[ChunkTask], workers: int, on_done) -> int:
    """Run tasks on local processes (spawn); a chunk whose worker died is resubmitted. -> retries."""
    if workers == 1:
        for task in tasks:
            on_done(task, run_chunk(task))
        return 0
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    queue = list(reversed(tasks))  # popped from the end: lowest chunk first
    attempts: dict[int, int] = {}
    retried = 0
    context = multiprocessing.get_context("spawn")
    while queue:
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
        running: dict[Any, ChunkTask] = {}
        lost: list[ChunkTask] = []
        try:
            while (queue or running) and not lost:
                while queue and len(running) < 2 * workers:
                    task = queue.pop()
                    running[pool.submit(run_chunk, task)] = task
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for fut in done:
                    task = running.pop(fut)
                    try:
                        rows = fut.result()
                    except BrokenProcessPool:
                        lost.append(task)
                        continue
                    on_done(task, rows)
        except BaseException:  # an error in a chunk, or Ctrl-C: do not wait for the others
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=not lost, cancel_futures=True)
        if lost:  # a worker died: the pool is gone with every chunk it still held
            lost += running.values()
            for task in lost:
                attempts[task.chunk] = attempts.get(task.chunk, 0) + 1
                if attempts[task.chunk] > RETRIES:
                    from jointlab.errors import JointlabError

                    raise JointlabError(f"chunk {task.chunk}: its worker died {RETRIES + 1} times; giving up")
            retried += len(lost)
            queue = sorted(queue + lost, key=lambda t: -t.chunk)
    return retried


def _dask(tasks: list[ChunkTask], address: str, on_done) -> int:
    """Send tasks to a Dask distributed scheduler; Dask retries a chunk whose worker died."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ConfigError("--executor dask://...: Dask is not installed; pip install jointlab[cluster]") from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise ConfigError(f"--executor: cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        nworkers = max(1, len(client.scheduler_info().get("workers", {})))
        window = 4 * nworkers
        queue = list(reversed(tasks))
        key = lambda t: f"jointlab-{t.sweep.fingerprint[:12]}-chunk-{t.chunk:05d}"  # noqa: E731

        def submit(task):
            return client.submit(run_chunk, task, key=key(task), retries=RETRIES, pure=False)

        first = [submit(queue.pop()) for _ in range(min(window, len(queue)))]
        by_key = {key(t): t for t in tasks}
        pending = as_completed(first)
        for fut in pending:
            rows = fut.result()
            on_done(by_key[fut.key], rows)
            fut.release()
            if queue:
                pending.add(submit(queue.pop()))
    finally:
        client.close()
    return 0


def plant_findings(sweep: Sweep) -> list[str]:
    """:func:`jointlab.experiments.runner.plant_findings` for every experiment on every plant of the
    sweep, each line prefixed ``experiment/plant:``."""
    from jointlab.experiments.models import plant as plant_of
    from jointlab.experiments.runner import plant_findings as findings_of

    out = []
    for e, base in enumerate(sweep.experiments):
        for p, name in enumerate(sweep.plants):
            exp = dataclasses.replace(base, plant=sweep.plant_options[e][p])
            out += [f"{base.name}/{name}: {line}" for line in findings_of(exp, plant_of(exp))]
    return out


def run_sweep(
    sweep: Sweep,
    out: Path,
    *,
    executor: str = "local",
    workers: int = 1,
    chunk_size: int | None = None,
    resume: bool = False,
    yes: bool = False,
    echo=print,
) -> SweepOutcome:
    """Run the chunks not yet on disk, then write results.csv (and .parquet) and return what was done."""
    import time

    check_size(sweep, yes=yes)
    kind, address = parse_executor(executor)
    for line in plant_findings(sweep):  # before any output: a spring the step cannot take raises
        echo(line)
    out = Path(out)
    size = prepare_output(out, sweep, chunk_size, resume=resume, workers=workers)
    for stray in (out / "chunks").glob(".*.part*"):  # temporaries of a killed run
        stray.unlink(missing_ok=True)
    todo = list(pending_chunks(out, sweep, size))
    nthread = default_nthread(workers) if kind == "local" else 1
    tasks = [ChunkTask(sweep, c, *chunk_bounds(sweep, c, size), nthread=nthread) for c in todo]
    left = sum(t.stop - t.start for t in tasks)
    echo(f"{sweep.name}: {sweep.total} runs in {chunk_count(sweep.total, size)} chunks of {size}; "
         f"{left} runs ({len(tasks)} chunks) to do on {executor}" + (f" with {workers} workers" if kind == "local" else ""))
    start = time.perf_counter()
    bar = _progress(sweep.total, sweep.total - left)
    done = [0]

    def on_done(task: ChunkTask, rows: list[dict[str, Any]]) -> None:
        write_chunk(out, task.chunk, rows, sweep.columns)
        done[0] += len(rows)
        bar.update(len(rows))
        bar.set_postfix_str(f"{left - done[0]} left", refresh=False)

    try:
        retried = _local(tasks, workers, on_done) if kind == "local" else _dask(tasks, address, on_done)
    finally:
        bar.close()
    wall = time.perf_counter() - start
    missing = list(pending_chunks(out, sweep, size))
    if missing:  # pragma: no cover - every task either wrote its chunk or raised
        raise ConfigError(f"{out}: chunks {missing[:5]} are missing after the run; rerun with --resume")
    results = concatenate(out, sweep, size)
    parquet = write_parquet(out)
    return SweepOutcome(sweep.total, left, len(tasks), retried, wall, results, parquet)

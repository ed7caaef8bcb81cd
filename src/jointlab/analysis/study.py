"""A boundaries study: rows of a boundaries file predicted on the linear model and bracketed on
MuJoCo by a bisection that runs every row's trial of one step in one batch.

A row is a base experiment file (its arm or robot, mismatch, plant and constant reference q_d),
one of its controllers, and a feature with its search range (:data:`~jointlab.analysis.boundaries.FEATURES`).
Each trial is an experiment document (:func:`trial_document`): the row's base file with the
feature set to the trial's value, one controller, the run started at the variant's rest point
moved by ``perturbation`` on every joint. Measured, it is a member of a
:func:`jointlab.sim.simulate` batch and judged by the ``stable`` column of a run's
summary (:func:`~jointlab.analysis.stability.run_verdict`); written out, it is a file ``jointlab
run`` runs to the same trajectory (the batch's member i is bit-identical to its single run).

Trials are grouped by plant: the rows that share a base plant share its MuJoCo model, and a
feature that only changes the controller (gain_scale, acceleration_cutoff_hz) keeps it, so one
batch takes them all; a feature that changes the plant (delay, period, filter, spring) makes a
group per value. Groups run in this process, or on a Dask scheduler (``executor``).
"""

from __future__ import annotations

import copy
import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from jointlab.analysis.boundaries import (FEATURES, MIN_PERIODS, Boundary, bisection_steps, check_applies,
                                       predict_boundary, variant)
from jointlab.errors import ConfigError

#: Features that change only the controller: their trials keep the row's plant (one batch).
CONTROLLER_FEATURES = ("gain_scale", "acceleration_cutoff_hz")
#: Keys of a base document that are not the plant's (a row's plant key leaves them out).
NOT_PLANT = ("name", "description", "duration", "initial", "reference", "controllers", "comparisons", "mismatch",
             "controller_model")


@dataclass(frozen=True)
class RowSpec:
    """One row of a boundaries file, ready to build (picklable: it travels to Dask workers).

    Attributes:
        name: the row's file stem (``<index>_<controller>_<arm>_<feature>``).
        document: the base experiment as a TOML document, reduced to the row's controller, its
            plant keys and q_d applied. source: the base file's path (relative paths in it).
        controller, arm: labels. feature, lo, hi: what is searched, in the feature's unit.
        duration: each trial's run [s] (at least :data:`MIN_PERIODS` periods). perturbation:
            the start's offset from the rest point [rad]. rel_tol: the bracket's relative width.
    """

    name: str
    document: dict
    source: str
    controller: str
    arm: str
    feature: str
    lo: float
    hi: float
    duration: float
    perturbation: float
    rel_tol: float

    @property
    def plant_key(self) -> str:
        doc = {k: v for k, v in self.document.items() if k not in NOT_PLANT}
        return json.dumps(doc, sort_keys=True, default=str)


@dataclass(frozen=True)
class Built:
    """A row built: its controller, plant, q_d [rad] and the experiment it came from."""

    controller: Any
    plant: Any
    q_d: tuple[float, ...]
    experiment: Any


#: Features that leave the rest point where it is: a delay, the speed filter and the measured-q̈
#: filter act on motion only (at rest they pass zero), so one rest point serves every value.
SAME_REST = ("delay_periods", "velocity_cutoff_hz", "acceleration_cutoff_hz")

_PLANTS: dict[str, Any] = {}
_RESTS: dict[tuple, np.ndarray] = {}
_BUILT: dict[str, Built] = {}


def build(row: RowSpec) -> Built:
    """The row's controller, plant and q_d (cached per process; rows with the same base plant share one
    Plant, hence one MuJoCo model)."""
    key = json.dumps([row.document, row.source], sort_keys=True, default=str)
    if key in _BUILT:
        return _BUILT[key]
    from jointlab.experiments.files import parse_experiment
    from jointlab.experiments.runner import build_controllers, controller_model_of, plant_of

    exp = parse_experiment(row.document, source=Path(row.source))
    if row.plant_key not in _PLANTS:
        _PLANTS[row.plant_key] = plant_of(exp)
    plant = _PLANTS[row.plant_key]
    model, _ = controller_model_of(exp)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        (_, controller, _), = build_controllers(exp, model, plant.control_period)
    q_d = tuple(float(v) for v in exp.reference.sample(np.array([0.0])).q[0])
    _BUILT[key] = Built(controller, plant, q_d, exp)
    return _BUILT[key]


def check_row(row: RowSpec, where: str) -> Built:
    """The row built and its feature checked against its controller and plant; ConfigError naming
    ``where`` (e.g. ``rows[3]``) otherwise."""
    try:
        built = build(row)
        check_applies(built.controller, built.plant, row.feature)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return built


# ---- trials ---------------------------------------------------------------------------------------
def periods(row: RowSpec, control_period: float) -> int:
    """Control periods of a trial at ``control_period`` [s]: the row's duration, at least :data:`MIN_PERIODS`."""
    return max(MIN_PERIODS, int(math.ceil(row.duration / control_period - 1e-9)))


def _listed(value: Any) -> Any:
    return [float(v) for v in value] if isinstance(value, (list, tuple, np.ndarray)) else value


def trial(row: RowSpec, value: float) -> tuple[Any, Any, np.ndarray, float, dict]:
    """(controller, plant, q0 [rad], duration [s], experiment document) of ``row`` at ``value``."""
    from jointlab.analysis.linear import rest_point

    base = build(row)
    c, p = variant(base.controller, base.plant, row.feature, value)
    same = row.feature in SAME_REST
    key = (row.name, json.dumps(row.document, sort_keys=True, default=str), None if same else float(value))
    if key not in _RESTS:
        try:
            _RESTS[key] = rest_point(c, p, base.q_d).q
        except ConfigError:  # no equilibrium: the run shows what happens instead
            _RESTS[key] = np.asarray(base.q_d, float)
    rest = _RESTS[key]
    q0 = np.asarray(rest, float) + row.perturbation
    steps = periods(row, p.control_period)
    duration = steps * p.control_period
    doc = copy.deepcopy(row.document)
    value_text = f"{int(value)}" if FEATURES[row.feature].integer else f"{value:.6g}"
    doc["name"] = f"{row.name}_at_{value_text}".replace("+", "")
    doc["description"] = f"{row.controller} ({row.arm}) at {row.feature} = {value_text} {FEATURES[row.feature].unit}"
    doc["duration"] = duration
    doc["initial"] = {"q": [float(v) for v in q0], "dq": [0.0] * len(q0)}
    plant = doc.get("plant", {})
    plant = {"preset": plant} if isinstance(plant, str) else dict(plant)
    entry = dict(doc["controllers"][0])
    if row.feature == "delay_periods":
        plant["delay_periods"] = int(value)
    elif row.feature == "control_period":
        plant["control_period"] = float(value)
        plant["substeps"] = int(p.options.substeps)
    elif row.feature == "joint_stiffness":
        plant["joint_stiffness"] = [float(value)]
    elif row.feature == "velocity_cutoff_hz":
        plant["velocity_cutoff_hz"] = float(value)
    elif row.feature == "acceleration_cutoff_hz":
        entry["acceleration_cutoff_hz"] = float(value)
    else:  # gain_scale: the variant's scaled gains, written out
        from jointlab.analysis.boundaries import SCALED_GAINS

        for f in SCALED_GAINS:
            if hasattr(c.gains, f):
                entry[f] = _listed(getattr(c.gains, f))
    doc["controllers"] = [entry]
    if plant:
        doc["plant"] = plant
    return c, p, q0, duration, doc


def group_key(row: RowSpec, value: float) -> str:
    """Trials with the same key share one plant and one horizon: one batch."""
    own = None if row.feature in CONTROLLER_FEATURES else [row.feature, float(value)]
    return json.dumps([row.plant_key, own, row.duration], sort_keys=True, default=str)


#: Fewest simulations a batch steps on two threads: below it the threads' hand-over each step
#: costs more than it saves (a batch of one stepped ~30x slower on 2 threads than on 1 here).
THREADED_BATCH = 32


def run_trials(items: Sequence[tuple[RowSpec, float]], nthread: int | None = None) -> list[tuple[bool, float, str]]:
    """Every (row, value) of one group as one batch (they share a plant and a horizon): per item
    (stable, growth per period, kind) by :func:`~jointlab.analysis.stability.run_verdict`.
    ``nthread``: the batch's threads (default 2 from :data:`THREADED_BATCH` simulations, else 1)."""
    nthread = nthread if nthread is not None else (2 if len(items) >= THREADED_BATCH else 1)
    from jointlab.analysis.stability import run_verdict
    from jointlab.sim import simulate
    from jointlab.sim.references import Constant

    built = [trial(row, v) for row, v in items]
    plant = built[0][1]
    durations = {round(d / plant.control_period) for _, _, _, d, _ in built}
    if len(durations) != 1:  # pragma: no cover - group_key keeps one horizon per group
        raise ConfigError("a batch of trials needs one horizon")
    refs = [Constant(build(row).q_d) for row, _ in items]
    from jointlab.sim.loop import mujoco_warnings_to_the_run

    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"), mujoco_warnings_to_the_run():
        runs = simulate(plant, [c for c, *_ in built], refs, duration=built[0][3],
                        q0=np.stack([q0 for _, _, q0, _, _ in built]), nthread=nthread)
    out = []
    for i in range(len(items)):
        v = run_verdict(runs[i])
        out.append((bool(v["stable"]), float(v["growth_per_period"]), str(v["kind"])))
    return out


# ---- the step-synchronous bisection ----------------------------------------------------------------
def bisection(row: RowSpec) -> Iterator[list[float]]:
    """A generator of the values to try, a list per step (both ends first); send it the verdicts
    (a ``(stable, growth_per_period, kind)`` per value). Its return value (StopIteration.value) is
    the :class:`Boundary`: :func:`~jointlab.analysis.boundaries.bisection_steps` on the row's range."""
    return (yield from bisection_steps(FEATURES[row.feature], row.lo, row.hi, row.rel_tol, "mujoco"))


@dataclass
class Progress:
    """What a measurement did: bisection steps, batches run, trials run, seconds in the batches."""

    steps: int = 0
    batches: int = 0
    trials: int = 0
    batch_seconds: float = 0.0
    sizes: list[int] = field(default_factory=list)


def measure_rows(rows: Sequence[RowSpec], *, executor: str = "local", progress: Progress | None = None) -> list[Boundary]:
    """Every row's MuJoCo bracket, the rows' bisections advanced together: each step's trials of
    all rows run as one batch per plant group (:func:`run_trials`), locally or on Dask."""
    import time

    from jointlab.studies.sweep import parse_executor

    kind, address = parse_executor(executor)
    progress = progress if progress is not None else Progress()
    gens = [bisection(r) for r in rows]
    asks: dict[int, list[float]] = {i: next(g) for i, g in enumerate(gens)}
    results: dict[int, Boundary] = {}
    client = None
    if kind == "dask":
        try:
            from dask.distributed import Client
        except ImportError:
            raise ConfigError("--executor dask://...: Dask is not installed; pip install jointlab[cluster]") from None
        client = Client(address, timeout="10s")
    try:
        while asks:
            progress.steps += 1
            groups: dict[str, list[tuple[int, int]]] = {}
            for i, values in asks.items():
                for j, v in enumerate(values):
                    groups.setdefault(group_key(rows[i], v), []).append((i, j))
            start = time.perf_counter()
            members = [[(rows[i], asks[i][j]) for i, j in g] for g in groups.values()]
            if client is None:
                answers = [run_trials(m) for m in members]
            else:
                answers = client.gather(client.map(run_trials, members, pure=False))
            progress.batch_seconds += time.perf_counter() - start
            progress.batches += len(members)
            progress.sizes += [len(m) for m in members]
            progress.trials += sum(len(m) for m in members)
            verdicts: dict[int, list[Any]] = {i: [None] * len(v) for i, v in asks.items()}
            for g, ans in zip(groups.values(), answers):
                for (i, j), (stable, growth, _) in zip(g, ans):
                    verdicts[i][j] = (stable, growth)
            nxt = {}
            for i in asks:
                try:
                    nxt[i] = gens[i].send(verdicts[i])
                except StopIteration as stop:
                    results[i] = stop.value
            asks = nxt
    finally:
        if client is not None:
            client.close()
    return [results[i] for i in range(len(rows))]


#: The prediction's bracket, as a fraction of the measured one's (0.5 % for a 2 % bracket).
PREDICTION_TOLERANCE = 0.25


def predict_rows(rows: Sequence[RowSpec]) -> list[Boundary]:
    """Every row's boundary on its linear sampled-data model (:func:`predict_boundary`)."""
    out = []
    for row in rows:
        b = build(row)
        out.append(predict_boundary(b.controller, b.plant, row.feature, q_d=b.q_d, lo=row.lo, hi=row.hi,
                                    rel_tol=row.rel_tol * PREDICTION_TOLERANCE))
    return out

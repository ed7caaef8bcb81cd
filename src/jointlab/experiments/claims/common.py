"""What every claim shares: the record, the labels, the runs' figures and the extra runs.

Units: SI throughout (rad, rad/s, N·m, s); the report's numbers enter only through
:mod:`jointlab.experiments.units`.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from jointlab.control import make_controller
from jointlab.control.design import SamplingWarning
from jointlab.experiments import models
from jointlab.experiments.files import Experiment
from jointlab.experiments.runner import ExperimentResult
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.sim.loop import Trajectory

Results = Mapping[str, ExperimentResult]

#: The four verdicts, and nothing else.
LABELS = ("reproduced", "reproduced, mechanism refuted", "not reproduced", "not decidable")

#: [rad] the lab's band for "stays at q_d" (sim.metrics.SETTLING_BAND).
BAND = 1e-3
#: The band for the report's "reaches the desired configuration": 2 % of the initial error, the
#: textbook settling band. The report judges from figures whose axes span about π/2 rad, where
#: 2 % (31 mrad) is a line's width and 1 mrad is not visible; the time to 1 mrad is given beside it.
REACH_FRACTION = 0.02
#: [s] the report's "within 100 iterations" at dt = 1 ms.
SPEC_TIME = 0.1
#: [rad] what the plant's integration may differ from a converged one (plant.options.CONVERGENCE_BOUND).
INTEGRATION_BOUND = 1e-6
#: A verdict whose deciding margin is below this many times the runs' measured integration error is
#: marked: an error estimate is good to its order of magnitude, so a factor 10 keeps it from deciding.
MARGIN_FACTOR = 10.0
#: pp_dr with eq. 12's measured q̈ in the report's files.
PP_DR_MEASURED = "pp_dr_meas"
#: The substeps of the extra runs at the report's gains: its fast loops need a finer step than the
#: default plant's 2 (fbl at the rule's gains: 2.3e-5 rad from DOP853 with 2, under the bound with 8).
FINE_SUBSTEPS = 8


@dataclass(frozen=True)
class Record:
    """One claim of the report and its verdict on this physics.

    Attributes:
        id: short key (``C1``, ``C7a`` ...), unique.
        quote: the report's words, verbatim from its text (whitespace may differ), >= 25 characters.
        claim: what is tested, in one sentence.
        measured: the figures, by name (numbers, lists per joint, SI units in the names' docs).
        threshold: the test applied to them.
        threshold_why: why that threshold.
        verdict: one of :data:`LABELS`.
        why: the reason for the verdict, and what else the figures show.
        kind: what kind of verdict: a measured comparison, a static balance, over draws, an analysis ...
        gains: which gains the figures come from: the report's by the unit rule, or the files'
            substitutes (and that no controller is retuned to a time the report states).
        figure: the plot under the run folder that shows it.
        authors: the same figure from the authors' own loop (jointlab.witness), or None.
        authors_why: why ``authors`` is None, or what it is.
        margin: how far the deciding figure lies from its threshold [rad], where the figure is a
            joint position or error (None for times, ratios, counts and exact equalities).
        integration_error: the largest one-period integration error measured on the runs of the
            claim's experiment (the folder of its ``figure``; every run of the reproduction when it
            names none) [rad] (jointlab.plant.accuracy), None when unmeasured.
        near_integration_error: the margin is below :data:`MARGIN_FACTOR` times that error: the
            verdict is decided by less than the physics step is known to.
        ladder: the difference ladder (:mod:`jointlab.experiments.claims.ladder`): the figure and
            the verdict it gives on each rung from the authors' map to the continuous plant, and
            ``moved_by``, the rungs whose change moves the verdict; None where the authors' loop
            has no figure for the claim.
    """

    id: str
    quote: str
    claim: str
    measured: Mapping[str, Any]
    threshold: str
    threshold_why: str
    verdict: str
    why: str
    kind: str
    gains: str
    figure: str = ""
    authors: Mapping[str, Any] | None = None
    authors_why: str = ""
    margin: float | None = None
    integration_error: float | None = None
    near_integration_error: bool = False
    ladder: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        if self.verdict not in LABELS:
            raise ValueError(f"claim {self.id}: verdict {self.verdict!r}; expected one of {LABELS}")
        if len(" ".join(self.quote.split())) < 25:
            raise ValueError(f"claim {self.id}: quote {self.quote!r} is shorter than 25 characters")

    def as_json(self) -> dict[str, Any]:
        return {k: plain(v) for k, v in dataclasses.asdict(self).items()}


def plain(value: Any) -> Any:
    """``value`` as JSON data: arrays to lists, numpy scalars to floats, NaN and inf to None."""
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v) for v in np.asarray(value, dtype=object).tolist()] if isinstance(value, np.ndarray) \
            else [plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    return value


# --- a claim as data: its words, and the function that judges it --------------------------------------
@dataclass(frozen=True)
class ClaimSpec:
    """A claim before it is judged: ``judge(ctx)`` returns the rest of its :class:`Record` as a dict
    (measured, threshold, threshold_why, verdict, why, gains, figure)."""

    id: str
    quote: str
    claim: str
    kind: str
    judge: Callable[["Context"], dict[str, Any]]


@dataclass
class Context:
    """The runs of one ``jointlab reproduce`` and the extra runs claims share (computed once)."""

    results: Results
    cache: dict[str, Any] = field(default_factory=dict)

    def integration_error(self, experiment: str | None = None) -> float | None:
        """The largest one-period integration error [rad] measured on the runs of ``experiment``
        (of every experiment when None or not among the results); None if none was measured."""
        chosen = [self.results[experiment]] if experiment in self.results else self.results.values()
        worst = [r.integration.worst_q for res in chosen for r in res.runs if getattr(r, "integration", None) is not None]
        return max(worst) if worst else None

    def once(self, key: str, make: Callable[[], Any]) -> Any:
        if key not in self.cache:
            self.cache[key] = make()
        return self.cache[key]

    def run(self, exp: str, label: str):
        return self.results[exp].by_label()[label]

    def traj(self, exp: str, label: str) -> Trajectory:
        return self.run(exp, label).trajectory

    def experiment(self, exp: str) -> Experiment:
        return self.results[exp].experiment


# --- figures of a run ---------------------------------------------------------------------------------
def final_error(tr: Trajectory) -> np.ndarray:
    """|e| per joint at the end of the run [rad]."""
    return np.abs(tr.e[-1])


def rms(tr: Trajectory) -> np.ndarray:
    """RMS error per joint over the run [rad]."""
    return np.sqrt(np.mean(tr.e**2, axis=0))


def peak_torque(tr: Trajectory) -> float:
    """max |tau_m| over the run and the joints [N·m, motor side]."""
    return float(np.abs(tr.u).max())


def time_in_band(tr: Trajectory, band: float) -> float:
    """The first time after which every joint's |e| stays within ``band`` [s]; NaN if never (or
    if the run stopped early)."""
    from jointlab.sim.metrics import settling_time

    return float(settling_time(tr.t, tr.e, band)) if tr.complete else float("nan")


def reach_time(tr: Trajectory) -> float:
    """:func:`time_in_band` for the band :data:`REACH_FRACTION` of the largest initial error [s]."""
    return time_in_band(tr, REACH_FRACTION * float(np.abs(tr.e[0]).max()))


def drive_limit() -> float:
    """The 2R's motor peak torque [N·m] of the ``realistic`` preset (jointlab.plant.presets)."""
    from jointlab.arm.params import ArmParams
    from jointlab.plant.presets import preset

    return float(np.max(preset("realistic", arm=ArmParams()).values["torque_limit"].value))


def fmt(v: Any) -> str:
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(fmt(x) for x in np.asarray(v, dtype=float).ravel()) + "]"
    v = float(v)
    return "nan" if not math.isfinite(v) else f"{v:.3g}"


def spec(exp: Experiment, label: str):
    return next(s for s in exp.controllers if s.label == label)


#: The plants of one evaluation's extra runs, by what builds them (:func:`plants_of_one_evaluation`).
_PLANTS: contextvars.ContextVar[dict | None] = contextvars.ContextVar("jointlab_claims_plants", default=None)


@contextlib.contextmanager
def plants_of_one_evaluation():
    """Within the block, the extra runs that share a plant (the same robot files, arm and ``[plant]``
    table: what :func:`jointlab.experiments.models.plant` builds from) share one built plant, which each
    run resets to its own initial state (``mj_resetData``): most of the claims' extra runs (the
    mismatch draws, the gain and surface grids) differ only in the controller, and building the MJCF
    and compiling it cost about as much as a short run. Nothing outlives the block."""
    token = _PLANTS.set({})
    try:
        yield
    finally:
        _PLANTS.reset(token)


def _plant(exp: Experiment):
    """The plant of ``exp``: the evaluation's plant for the same robot, arm and options, else a new one."""
    cache = _PLANTS.get()
    if cache is None:
        return models.plant(exp)
    try:
        key = (exp.robot, exp.arm, exp.plant)
        hash(key)
    except TypeError:  # not hashable: never shared
        return models.plant(exp)
    if key not in cache:
        cache[key] = models.plant(exp)
    return cache[key]


def simulate_extra(exp: Experiment, ctrl_type: str, gains: Any, model: ControllerModel, *, arm=None,
                   duration: float | None = None, substeps: int | None = None) -> tuple[Any, Trajectory]:
    """One extra run of ``exp`` on its own plant (``arm`` replaces the plant's arm, ``substeps`` its
    integration's): (controller, trajectory). The simulate it calls is
    ``jointlab.experiments.reproduction.simulate``, the one seam the benchmarks time."""
    from jointlab.experiments import reproduction

    run_exp = exp if arm is None else dataclasses.replace(exp, arm=arm)
    if substeps is not None:
        run_exp = dataclasses.replace(run_exp, plant=dataclasses.replace(run_exp.plant, substeps=substeps))
    plant = _plant(run_exp)
    with warnings.catch_warnings():  # the report's gains by the rule are too fast to sample: that is the finding
        warnings.simplefilter("ignore", SamplingWarning)
        ctrl = make_controller(ctrl_type, gains, model, dt=plant.control_period)
    tr = reproduction.simulate(plant, ctrl, exp.reference, duration=exp.duration if duration is None else duration,
                               q0=np.array(exp.q0), dq0=np.array(exp.dq0))[0]
    return ctrl, tr


def verdict(holds: bool, *, mechanism_refuted: bool = False) -> str:
    if not holds:
        return "not reproduced"
    return "reproduced, mechanism refuted" if mechanism_refuted else "reproduced"


#: The ``gains`` text of a claim judged on the shipped files' gains.
FILE_GAINS = ("the shipped file's gains (substitutes where the report's, by the unit rule, cannot run on a "
              "1 ms loop: jointlab.experiments.units); no controller retuned to a time the report states")

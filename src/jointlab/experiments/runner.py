"""Run an experiment: every controller against the MuJoCo plant, results written whole to disk.

Per experiment folder ``DIR/<experiment>/``: ``<label>.csv`` and ``<label>.json`` per controller,
``controller_model.urdf`` (the exact model the controllers used), ``plant.xml`` (the exact plant,
its timestep and integrator included), ``summary.csv``, ``summary.md``
and ``plots.json`` (figure groups for :mod:`jointlab.viz.plots`). All controllers are built, and their
gains validated, before the first one runs; a run that diverges keeps its rows up to the stop and
is marked incomplete, and the others still run.
"""

from __future__ import annotations

import platform
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from jointlab import __version__
from jointlab.control import Controller, controller_class, make_controller
from jointlab.errors import ConfigError
from jointlab.usercode import USER_ERRORS, UserCodeError, controller_label, is_user_class, module_roots, user_code_error
from jointlab.experiments import models
from jointlab.experiments.files import Experiment
from jointlab.sim.metrics import RunMetrics, run_metrics
from jointlab.analysis.stability import run_verdict  # the summary's stable column (docs/boundaries.md)
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.io.outputs import atomic_write_text, table_csv, table_markdown, write_csv, write_json
from jointlab.plant.accuracy import IntegrationError, integration_error
from jointlab.plant.mujoco_plant import Plant
from jointlab.sim import simulate
from jointlab.sim.loop import Trajectory


#: The file that marks an experiment folder whose runs stopped at a user's code failure (no summary).
INCOMPLETE_FILE = "incomplete.json"


@dataclass
class RunResult:
    """One controller's run of an experiment."""

    label: str
    controller: Controller
    trajectory: Trajectory
    metrics: RunMetrics
    warnings: list[str]
    #: the plant's one-period integration error measured on this run (jointlab.plant.accuracy)
    integration: IntegrationError | None = None


@dataclass
class ExperimentResult:
    experiment: Experiment
    model: ControllerModel
    mismatch_info: dict[str, Any] | None
    runs: list[RunResult]

    def by_label(self) -> dict[str, RunResult]:
        return {r.label: r for r in self.runs}


def versions() -> dict[str, str]:
    """Versions of everything that decides the numbers, for the metadata."""
    from importlib.metadata import version  # python-control's own version, without importing it (seconds)

    import mujoco
    import pinocchio
    import scipy

    return {
        "jointlab": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "mujoco": mujoco.__version__,
        "pinocchio": pinocchio.__version__,
        "control": version("control"),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
    }


def plant_of(exp: Experiment) -> Plant:
    """The MuJoCo plant of ``exp`` (see :func:`jointlab.experiments.models.plant`)."""
    return models.plant(exp)


def controller_model_of(exp: Experiment) -> tuple[ControllerModel, dict[str, Any] | None]:
    """The controller-side model and its mismatch record (see :func:`jointlab.experiments.models.controller_side`)."""
    side = models.controller_side(exp)
    return side.model, side.info


def plant_findings(exp: Experiment, plant: Plant) -> list[str]:
    """What :func:`jointlab.plant.safety.check_plant` finds for ``exp``'s plant over its start and
    its reference (ConfigError, before any output, for a spring its step cannot integrate)."""
    from jointlab.plant.safety import check_plant

    t = np.linspace(0.0, exp.duration, 201)
    return check_plant(plant, np.vstack([np.array(exp.q0)[None], exp.reference.sample(t).q]))


def _user_roots(cls: type) -> list[Path]:
    """The files and folders of a user's controller class (for its frames in error reports)."""
    import inspect

    roots = module_roots(cls.__module__)
    try:
        roots.append(Path(inspect.getsourcefile(cls) or "").resolve())
    except (TypeError, OSError):
        pass
    return [r for r in roots if str(r) not in ("", ".")]


def build_controllers(exp: Experiment, model: ControllerModel, dt: float) -> list[tuple[str, Controller, list[str]]]:
    """Every controller of the file, gains validated, with the design warnings each raised.

    A user's controller (``module:Class``, an entry point) whose gains' checks or constructor
    raise anything but a ConfigError is a :class:`~jointlab.usercode.UserCodeError` (exit 2) naming
    the controller, its module and the exception, with the user's frames; a shipped controller whose
    design the numbers break is a one-line ConfigError."""
    built = []
    for i, spec in enumerate(exp.controllers):
        where = f"controllers[{i}] ({spec.label})"
        cls = controller_class(spec.type, where=f"controllers[{i}].type")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                ctrl = make_controller(spec.type, spec.gains, model, dt=dt, where=where)
            except ConfigError:
                raise
            except USER_ERRORS as exc:
                if is_user_class(cls):
                    raise user_code_error(exc, where=where, what=f"building {controller_label(spec.label, cls)}",
                                          roots=_user_roots(cls)) from None
                if not isinstance(exc, Exception):
                    raise
                # a design the numbers break (e.g. Q = 1e308)
                raise ConfigError(f"{where}: the design failed on these gains ({type(exc).__name__}: {exc}); "
                                  "expected gains of a sane size") from None
        built.append((spec.label, ctrl, [f"{w.category.__name__}: {w.message}" for w in caught]))
    return built


def try_user_laws(exp: Experiment, built: list[tuple[str, Controller, list[str]]]) -> None:
    """Run each user controller's ``setup()`` (on the whole run's reference) and its law once, at
    t = 0 from the file's initial state, before any output exists: a ConfigError its setup raises, or anything else it raises (but the
    numerical errors a run classifies as ``controller_error``), fails the command here (exit 2)."""
    from jointlab.control.base import CONTROLLER_ERRORS, stack_setups

    users = [(i, label, ctrl) for i, (label, ctrl, _) in enumerate(built) if is_user_class(type(ctrl))]
    if not users:
        return
    dt = exp.plant.control_period
    t = np.arange(int(round(exp.duration / dt)) + 1) * dt
    with np.errstate(all="ignore"):
        ref = exp.reference.sample(t)  # the whole run's reference, as the run's setup() gets it
    for i, label, ctrl in users:
        cls = type(ctrl)
        where = f"controllers[{i}] ({label})"
        try:
            with np.errstate(all="ignore"):
                p = stack_setups([ctrl], [ref], rows=len(t))  # setup() and prepare(), as in the run
                p.x[0, :ctrl.n], p.x[0, ctrl.n:] = np.array(exp.q0), np.array(exp.dq0)
                cls.law(p, 0, p.x, p.u)  # the first period from the initial state
        except ConfigError as exc:
            msg = str(exc)
            raise ConfigError(msg if msg.startswith(where) else f"{where}: setup() of {controller_label(label, cls)}: {msg}") from None
        except CONTROLLER_ERRORS:
            continue  # the run stops there, classified (failure_kind = controller_error)
        except USER_ERRORS as exc:
            raise user_code_error(exc, where=where, what=f"the first period of {controller_label(label, cls)} (setup() and law)",
                                  roots=_user_roots(cls)) from None


def check_reference(exp: Experiment) -> None:
    """ConfigError unless ``exp``'s reference is finite (q_d, q̇_d, q̈_d) at every control step of
    the run: a time scale or amplitude that overflows is refused before any output exists."""
    dt = exp.plant.control_period
    t = np.arange(int(round(exp.duration / dt)) + 1) * dt
    try:
        with np.errstate(all="ignore"):
            samples = exp.reference.sample(t)
    except (OverflowError, ZeroDivisionError) as exc:
        raise ConfigError(f"reference: q_d(t) over 0..{exp.duration:g} s overflows ({exc}); expected numbers a double can hold") from None
    except ConfigError as exc:
        raise ConfigError(f"reference: {exc}") from None
    for what, values in (("q_d", samples.q), ("its velocity", samples.dq), ("its acceleration", samples.ddq)):
        bad = ~np.isfinite(values)
        if bad.any():
            row, joint = (int(v) for v in np.argwhere(bad)[0])
            raise ConfigError(f"reference: {what} is not finite at t = {t[row]:.6g} s, joint {joint + 1} (the "
                              f"{exp.reference_table.get('kind', 'reference')} overflows); expected numbers a double can hold")
    from jointlab.schema.sections import reference_rate

    reference_rate(exp.reference, dt)  # no faster than the loop samples (the schema's stated bound)


def check_comparisons(exp: Experiment) -> None:
    """ConfigError unless ``exp``'s [comparisons] can name figures (not a standard figure's name)."""
    from jointlab.viz.plots import check_comparisons as check

    try:
        check([(k, list(v)) for k, v in exp.comparisons])
    except ConfigError as exc:
        raise ConfigError(str(exc).replace("comparisons[", "[comparisons] entry ", 1)) from None


@dataclass
class Prepared:
    """What every run of an experiment needs, built and checked: the plant and what its checks
    found, the controller model and its mismatch record, every controller with its warnings."""

    plant: Plant
    model: ControllerModel
    info: dict[str, Any] | None
    built: list[tuple[str, Controller, list[str]]]


def prepare(exp: Experiment) -> Prepared:
    """Build and check everything ``exp``'s runs need before any output is made: the reference
    over the whole run, the comparison groups, the plant (MuJoCo compiles it), the controller model
    (Pinocchio loads it) and every controller (gains, poles, designs). Raises ConfigError or
    ModelError, one line each."""
    check_reference(exp)
    check_comparisons(exp)
    plant = plant_of(exp)
    findings = plant_findings(exp, plant)
    model, info = controller_model_of(exp)
    built = [(label, ctrl, findings + warns) for label, ctrl, warns in build_controllers(exp, model, plant.control_period)]
    try_user_laws(exp, built)
    return Prepared(plant=plant, model=model, info=info, built=built)


def run_experiment(
    exp: Experiment,
    *,
    prepared: Prepared | None = None,
    on_start: Callable[[ControllerModel, dict[str, Any] | None, str | None], None] | None = None,
    on_run: Callable[[RunResult], None] | None = None,
) -> ExperimentResult:
    """Simulate every controller of ``exp`` (built by :func:`prepare`, unless ``prepared`` is
    given). ``on_start`` gets the controller model, its mismatch record and the plant's exact
    MJCF once every controller is built; ``on_run`` is called after each run (to write it)."""
    prepared = prepared if prepared is not None else prepare(exp)
    plant, model, info, built = prepared.plant, prepared.model, prepared.info, prepared.built
    if on_start is not None:
        on_start(model, info, plant.xml)
    runs = []
    for i, (label, ctrl, warns) in enumerate(built):
        try:
            # a law or setup whose numbers overflow stops its run, classified (non-finite torque,
            # MuJoCo's bound): NumPy's RuntimeWarnings on the way say nothing more to the user
            with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
                traj = simulate(plant, ctrl, exp.reference, duration=exp.duration, q0=np.array(exp.q0), dq0=np.array(exp.dq0),
                                noise_keys=[exp.mismatch.seed if exp.mismatch is not None else None])[0]  # as its sweep member's
        except USER_ERRORS as exc:
            cls = type(ctrl)
            if not is_user_class(cls):
                raise
            raise user_code_error(exc, where=f"controllers[{i}] ({label})", what=f"the law of {controller_label(label, cls)}",
                                  roots=_user_roots(cls), exit_code=1) from None
        result = RunResult(label=label, controller=ctrl, trajectory=traj, metrics=run_metrics(traj), warnings=warns,
                           integration=integration_error(plant, traj))
        runs.append(result)
        if on_run is not None:
            on_run(result)
    return ExperimentResult(experiment=exp, model=model, mismatch_info=info, runs=runs)


def summary_rows(result: ExperimentResult) -> list[dict[str, Any]]:
    return [{"controller": r.label, "type": r.controller.name, **r.metrics.row(),
             "stable": run_verdict(r.trajectory)["stable"]} for r in result.runs]


def write_run(out: Path, run: RunResult, exp: Experiment, model: ControllerModel, info) -> None:
    write_csv(out / f"{run.label}.csv", run.trajectory.columns())
    meta = {
        "experiment": exp.name,
        "controller": run.label,
        "type": run.controller.name,
        "description": exp.description,
        "arm": exp.arm.to_dict() if exp.arm is not None else None,
        "robot": {"mjcf": str(exp.robot.mjcf), "urdf": str(exp.robot.urdf)} if exp.robot is not None else None,
        "controller_arm": model.params.to_dict() if model.params is not None else None,
        "controller_model": model.describe(),
        "mismatch": info,
        "duration": exp.duration,
        "dt": run.controller.dt,
        "plant": exp.plant.to_dict(),
        "q0": list(exp.q0),
        "dq0": list(exp.dq0),
        "reference": dict(exp.reference_table),
        "design": run.controller.describe(),
        "metrics": run.metrics.row(),
        "complete": run.trajectory.complete,
        "failure": run.trajectory.failure,
        "failure_kind": run.trajectory.failure_kind,
        "stability": run_verdict(run.trajectory),  # the stable column's verdict and rate per period
        "warnings": run.warnings,
        # the plant's own integration error on this run: sampled periods re-integrated at 4x the substeps
        "integration_error": run.integration.to_dict() if run.integration is not None else None,
        "versions": versions(),
    }
    write_json(out / f"{run.label}.json", meta)


def run_and_write(exp: Experiment, out_dir: Path, *, echo: Callable[[str], None] = print,
                  prepared: Prepared | None = None) -> ExperimentResult:
    """Run ``exp`` (as :func:`prepare` built it, or ``prepared``) and write its folder
    ``out_dir/<name>/``; returns the results.

    If a user's law fails mid-run (:class:`~jointlab.usercode.UserCodeError`, exit 1), the runs
    written before it are kept whole, no summary is written, and ``incomplete.json`` records the
    failure and which runs are missing; the error is raised again, saying so."""
    out = Path(out_dir) / exp.name
    prepared = prepared if prepared is not None else prepare(exp)
    model_box: dict[str, Any] = {}
    done: list[str] = []

    def on_run(run: RunResult) -> None:
        write_run(out, run, exp, model_box["model"], model_box["info"])
        done.append(run.label)
        status = "" if run.trajectory.complete else f"  INCOMPLETE: {run.trajectory.failure}"
        for w in run.warnings:
            echo(f"  {exp.name}/{run.label}: {w}")
        if status:
            echo(f"  {exp.name}/{run.label}:{status}")

    def on_start(model: ControllerModel, info: dict[str, Any] | None, plant_xml: str | None) -> None:
        model_box.update(model=model, info=info)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out / "controller_model.urdf", model.urdf)
        if plant_xml is not None:
            atomic_write_text(out / "plant.xml", plant_xml)

    try:
        result = run_experiment(exp, prepared=prepared, on_start=on_start, on_run=on_run)
    except UserCodeError as exc:
        if not model_box:
            raise
        missing = [label for label, _, _ in prepared.built if label not in done]
        write_json(out / INCOMPLETE_FILE, {"experiment": exp.name, "complete": False, "failure": str(exc),
                                           "runs_written": done, "runs_missing": missing})
        kept = f"; kept the runs before it ({', '.join(done) or 'none'}) in {out}, marked incomplete ({INCOMPLETE_FILE})"
        raise UserCodeError(str(exc) + kept, frames=exc.frames, exit_code=exc.exit_code) from None
    rows = summary_rows(result)
    atomic_write_text(out / "summary.csv", table_csv(rows))
    atomic_write_text(out / "summary.md", f"# {exp.name}\n\n{exp.description}\n\n" + table_markdown(rows))
    write_json(out / "plots.json", {"title": exp.description or exp.name, "comparisons": [[k, list(v)] for k, v in exp.comparisons]})
    return result


#: Bytes per CSV cell (15 significant digits, sign, exponent, comma), for disk-space estimates.
_CSV_CELL_BYTES = 23
#: Rough sizes of one figure and one second of 640x480 H.264 video [bytes].
_FIGURE_BYTES = 600_000
_VIDEO_BYTES_PER_S = 400_000


def estimate_output_bytes(experiments: list[Experiment], *, video: bool) -> int:
    """An upper estimate of what writing ``experiments`` takes on disk [bytes]."""
    total = 0
    for exp in experiments:
        rows = int(round(exp.duration / 1e-3)) + 1
        cols = 1 + 9 * exp.n  # t, q, dq, qd, dqd, e, u, tau, and up to two internals
        per_run = rows * cols * _CSV_CELL_BYTES + 20_000
        total += len(exp.controllers) * per_run + 8 * _FIGURE_BYTES
        if video:
            total += (len(exp.controllers) + 1) * int(exp.duration * _VIDEO_BYTES_PER_S)
    return total


def format_summary(result: ExperimentResult) -> str:
    """The summary table as aligned text for the terminal."""
    head = ["controller", "rms e [rad]", "max|e| [rad]", "final|e| [rad]", "settle [s]", "∫u² [N²m²s]", "peak|u| [N·m]"]
    lines = []
    for r in result.runs:
        m = r.metrics
        lines.append(
            [
                r.label + ("" if m.complete else " (diverged)"),
                " ".join(f"{v:.3g}" for v in m.rms_error),
                f"{m.max_error:.3g}",
                f"{m.final_error:.3g}",
                "never" if np.isnan(m.settling_time) else f"{m.settling_time:.3f}",
                f"{m.effort:.3g}",
                f"{m.peak_torque:.3g}",
            ]
        )
    widths = [max(len(h), *(len(row[i]) for row in lines)) for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [fmt.format(*head), fmt.format(*("-" * w for w in widths))]
    out += [fmt.format(*row) for row in lines]
    return "\n".join(out)

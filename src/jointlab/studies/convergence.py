"""Which integration of a control period is converged: the measurement behind the plant's default.

For a ladder of (integrator, substeps) settings, every shipped experiment a user reproduces (the
report's, :data:`jointlab.experiments.REPORT_EXPERIMENTS`, and the 7R's, every controller in them)
is run on a plant integrated that way and compared with a converged reference: the same runs on
MuJoCo's RK4 at a much finer step (:data:`REFERENCE`), itself checked against twice as many
substeps (:data:`REFERENCE_CHECK`). Per setting the study records the largest |Δq| [rad] over every
row, joint, experiment and controller (and which run was the worst), and the cost of integrating
one control period as a ratio to one Euler ``mj_step`` of one control period on the same model,
both timed alternately in this process (median of the per-repeat ratios).

A run that stops early (diverges, or MuJoCo warns) in the setting or in the reference is compared
over the rows both have and reported as such (:attr:`RunError.stopped`).

A witness outside MuJoCo, :func:`continuous_run`: the same controller's law, every control period,
on SciPy's DOP853 (rtol 1e-12) integrating Pinocchio's ABA of the plant's URDF with the plant's
armature, viscous friction, gear and gravity, its torque held over the period.

The plant's default (:data:`jointlab.plant.options.DEFAULT_INTEGRATOR`, ``DEFAULT_SUBSTEPS``) is
the cheapest setting of the ladder whose max |Δq| is at most
:data:`~jointlab.plant.options.CONVERGENCE_BOUND` on every experiment (:func:`cheapest_converged`);
``jointlab check --convergence`` prints the table.
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import mujoco
import numpy as np

from jointlab.experiments import EXPERIMENTS_DIR, REPORT_EXPERIMENTS
from jointlab.experiments.files import Experiment, load_experiment
from jointlab.plant.options import CONVERGENCE_BOUND, DEFAULT_INTEGRATOR, DEFAULT_SUBSTEPS

#: The 7R experiments a user reproduces (beside the report's).
ROBOT_EXPERIMENTS = ("iiwa14_regulation", "iiwa14_tracking", "iiwa14_regulation_mismatch", "iiwa14_tracking_mismatch")

#: Every shipped experiment the study runs by default, in this order.
SHIPPED_EXPERIMENTS = REPORT_EXPERIMENTS + ROBOT_EXPERIMENTS

Setting = tuple[str, int]

#: The settings measured: (integrator, substeps per control period).
LADDER: tuple[Setting, ...] = (
    ("Euler", 1), ("Euler", 10), ("Euler", 100),
    ("implicitfast", 1), ("implicitfast", 10),
    ("RK4", 1), ("RK4", 2), ("RK4", 4), ("RK4", 8),
)
#: The shorter ladder of ``--quick``.
QUICK_LADDER: tuple[Setting, ...] = (("Euler", 1), ("Euler", 10), ("implicitfast", 1), ("RK4", 1), ("RK4", 2), ("RK4", 4))

#: The converged reference, and the finer run that checks it is converged. RK4's error falls as
#: h⁴: RK4 x2 is within 9e-7 rad of it on every shipped run, so RK4 x32 is within ~1e-11, and
#: RK4 x64 against x128 measured 8e-13 rad (the check runs x64 against this reference).
REFERENCE: Setting = ("RK4", 32)
REFERENCE_CHECK: Setting = ("RK4", 64)
#: The reference of ``--quick`` (no check run): within ~2e-10 rad of the converged motion.
QUICK_REFERENCE: Setting = ("RK4", 16)

#: The default setting of the plant.
DEFAULT: Setting = (DEFAULT_INTEGRATOR, DEFAULT_SUBSTEPS)

#: Runs the DOP853 witness checks in the full study: (experiment, controller) -- the worst run of
#: the ladder and a tracking run.
WITNESS_RUNS = (("regulation_mismatch", "fbl"), ("tracking", "fbl"))

#: DOP853's tolerances (relative, absolute).
WITNESS_RTOL = 1e-12
WITNESS_ATOL = 1e-12


def label(setting: Setting) -> str:
    """``"RK4 x4"``."""
    return f"{setting[0]} x{setting[1]}"


# --- results ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunError:
    """One controller's run of one experiment in one setting, against the reference.

    Attributes:
        experiment, controller: which run.
        max_dq: largest |q − q_ref| [rad] over the rows both runs have, every joint.
        rows: rows compared; ``total_rows`` the run's full length.
        stopped: "" when both runs are complete, else who stopped and why.
    """

    experiment: str
    controller: str
    max_dq: float
    rows: int
    total_rows: int
    stopped: str = ""

    @property
    def case(self) -> str:
        return f"{self.experiment}/{self.controller}"


@dataclass
class SettingResult:
    """One setting of the ladder.

    Attributes:
        setting: (integrator, substeps).
        runs: one :class:`RunError` per experiment and controller.
        cost: per model ("2R", "7R"), the cost of one control period as a ratio to one Euler
            ``mj_step`` of one control period on the same model (median of paired repeats).
    """

    setting: Setting
    runs: list[RunError] = field(default_factory=list)
    cost: dict[str, float] = field(default_factory=dict)

    @property
    def worst(self) -> RunError:
        return max(self.runs, key=lambda r: (np.nan_to_num(r.max_dq, nan=np.inf), r.case))

    @property
    def max_dq(self) -> float:
        return self.worst.max_dq

    @property
    def max_cost(self) -> float:
        return max(self.cost.values()) if self.cost else float("nan")

    def per_experiment(self) -> dict[str, float]:
        """max |Δq| [rad] per experiment (NaN when a run had no row to compare)."""
        out: dict[str, float] = {}
        for r in self.runs:
            prev = out.get(r.experiment, 0.0)
            out[r.experiment] = r.max_dq if np.isnan(r.max_dq) else max(prev, r.max_dq)
        return out

    def converged(self, bound: float = CONVERGENCE_BOUND) -> bool:
        """max |Δq| <= bound on every experiment."""
        return all(v <= bound for v in self.per_experiment().values())


@dataclass
class Witness:
    """The DOP853 witness against MuJoCo for one run: max |Δq| [rad] of each setting compared."""

    experiment: str
    controller: str
    max_dq: dict[Setting, float]


@dataclass
class ConvergenceStudy:
    """The ladder, the reference's own check, the DOP853 witness and what they ran on."""

    settings: list[SettingResult]
    reference: Setting
    reference_check: SettingResult | None
    experiments: tuple[str, ...]
    bound: float = CONVERGENCE_BOUND
    witness: list[Witness] = field(default_factory=list)
    seconds: float = 0.0

    def cheapest_converged(self) -> SettingResult | None:
        return cheapest_converged(self.settings, self.bound)

    def result(self, setting: Setting) -> SettingResult | None:
        return next((s for s in self.settings if s.setting == setting), None)

    @property
    def stopped(self) -> list[RunError]:
        """Runs that stopped early in some setting or in the reference (each case once)."""
        seen: dict[str, RunError] = {}
        for s in ([self.reference_check] if self.reference_check else []) + self.settings:
            for r in s.runs:
                if r.stopped and r.case not in seen:
                    seen[r.case] = r
        return list(seen.values())


def cheapest_converged(settings: Sequence[SettingResult], bound: float = CONVERGENCE_BOUND) -> SettingResult | None:
    """The setting with max |Δq| <= ``bound`` on every experiment and the least cost (its largest
    ratio over the models; fewer substeps on a tie); None when none is."""
    ok = [s for s in settings if s.converged(bound)]
    return min(ok, key=lambda s: (s.max_cost, s.setting[1])) if ok else None


# --- running ----------------------------------------------------------------------------------
def shipped_file(name: str, directory: Path = EXPERIMENTS_DIR, *, where: str = "--experiments") -> Path:
    """``directory/<name>.toml`` for a shipped experiment's bare name; ConfigError naming ``where``
    for anything that is not one (a path, ``..``, a separator, a name with no file)."""
    from jointlab.errors import ConfigError

    names = sorted(p.stem for p in Path(directory).glob("*.toml"))
    if not isinstance(name, str) or not name or any(c in name for c in "/\\\0") or name.startswith(".") or name not in names:
        raise ConfigError(f"{where}: no shipped experiment {name!r}; expected some of: {', '.join(names)} "
                          "(names, not paths)")
    return Path(directory) / f"{name}.toml"


def load(names: Iterable[str], directory: Path = EXPERIMENTS_DIR) -> list[Experiment]:
    """The shipped experiment files ``directory/<name>.toml`` (bare names only: ``..`` and paths are
    refused by :func:`shipped_file`)."""
    return [load_experiment(shipped_file(name, directory)) for name in names]


def with_setting(exp: Experiment, setting: Setting) -> Experiment:
    """``exp`` with its plant integrated as ``setting`` says (every other plant option kept)."""
    integrator, substeps = setting
    return dataclasses.replace(exp, plant=dataclasses.replace(exp.plant, integrator=integrator, substeps=substeps))


@dataclass
class Runs:
    """Runs of one experiment, one per controller: q (rows, nsim, n) [rad], rows kept, failures."""

    q: np.ndarray
    kept: np.ndarray
    failures: list[str | None]


def controllers_of(exp: Experiment) -> list:
    """Every controller of ``exp``, built on its controller model for its control period."""
    from jointlab.experiments import models
    from jointlab.experiments.runner import build_controllers

    model = models.controller_model(exp)
    return [c for _, c, _ in build_controllers(exp, model, exp.plant.control_period)]


def run_setting(exp: Experiment, controllers: Sequence, setting: Setting, *, nthread: int = 2) -> Runs:
    """Every controller of ``exp`` on its plant integrated as ``setting``, in one batch (each
    simulation bit-identical to its single run)."""
    from jointlab.experiments import models
    from jointlab.sim import simulate

    plant = models.plant(with_setting(exp, setting))
    out = simulate(plant, list(controllers), exp.reference, duration=exp.duration, q0=np.array(exp.q0),
                         dq0=np.array(exp.dq0), nthread=nthread)
    return Runs(np.array(out.q), np.array(out.kept), list(out.failures))


def compare(exp: Experiment, labels: Sequence[str], runs: Runs, ref: Runs, *, what: str = "reference") -> list[RunError]:
    """Per controller, max |Δq| [rad] over the rows both runs have (NaN when they share none)."""
    out = []
    total = int(runs.q.shape[0])
    for i, name in enumerate(labels):
        rows = int(min(runs.kept[i], ref.kept[i]))
        d = float(np.max(np.abs(runs.q[:rows, i] - ref.q[:rows, i]))) if rows else float("nan")
        notes = []
        if runs.failures[i] is not None:
            notes.append(f"setting: {runs.failures[i]}")
        if ref.failures[i] is not None:
            notes.append(f"{what}: {ref.failures[i]}")
        out.append(RunError(exp.name, name, d, rows, total, "; ".join(notes)))
    return out


def step_cost(exp: Experiment, setting: Setting, *, repeats: int = 9, work: int = 4000) -> float:
    """Cost of one control period integrated as ``setting``, as a ratio to one Euler ``mj_step`` of
    one control period on the same model. Both are timed alternately from the experiment's start
    with zero control, ``repeats`` times, over about ``work`` physics steps each; the median of the
    per-repeat ratios."""
    from jointlab.experiments import models

    subject = models.plant(with_setting(exp, setting))
    base = models.plant(with_setting(exp, ("Euler", 1)))
    q0 = np.array(exp.q0)

    def timer(plant) -> Callable[[], float]:
        m, d, k = plant.model, plant.data, plant.substeps
        count = max(50, work // k)

        def run() -> float:
            plant.reset(q0)
            t0 = time.perf_counter()
            for _ in range(count):
                mujoco.mj_step(m, d, k)
            return (time.perf_counter() - t0) / count

        return run

    a, b = timer(subject), timer(base)
    a(), b()  # warm the caches
    ratios = []
    for _ in range(repeats):
        tb = b()
        ratios.append(a() / tb)
    return float(statistics.median(ratios))


def model_label(exp: Experiment) -> str:
    """"2R", "7R": the model a cost is measured on."""
    return f"{exp.n}R"


def study(experiments: Sequence[str | Experiment] = SHIPPED_EXPERIMENTS, *, ladder: Sequence[Setting] = LADDER,
          reference: Setting = REFERENCE, reference_check: Setting | None = REFERENCE_CHECK,
          witness: Sequence[tuple[str, str]] = WITNESS_RUNS, bound: float = CONVERGENCE_BOUND,
          nthread: int = 2, repeats: int = 9, echo: Callable[[str], None] | None = None) -> ConvergenceStudy:
    """Run the ladder on ``experiments`` (shipped names or Experiment objects) against
    ``reference`` (see the module docstring). The default setting is always measured, appended to
    the ladder when missing. ``witness`` names (experiment, controller) runs also checked against
    :func:`continuous_run`, for the reference and the default (skipped for experiments not run)."""
    t0 = time.perf_counter()
    exps = [e if isinstance(e, Experiment) else load([e])[0] for e in experiments]
    ladder = list(dict.fromkeys(ladder))
    if DEFAULT not in ladder:
        ladder.append(DEFAULT)
    results = {s: SettingResult(s) for s in ladder}
    check = SettingResult(reference_check) if reference_check is not None else None
    costed: dict[str, Experiment] = {}
    witnessed: list[Witness] = []
    for exp in exps:
        costed.setdefault(model_label(exp), exp)
        controllers = controllers_of(exp)
        labels = [c.label for c in exp.controllers]
        ref = run_setting(exp, controllers, reference, nthread=nthread)
        if check is not None:
            fine = run_setting(exp, controllers, reference_check, nthread=nthread)
            check.runs += compare(exp, labels, ref, fine, what=label(reference_check))
        runs = {}
        for s in ladder:
            runs[s] = run_setting(exp, controllers, s, nthread=nthread)
            results[s].runs += compare(exp, labels, runs[s], ref)
        for name, ctrl_label in witness:
            if name == exp.name and ctrl_label in labels:
                i = labels.index(ctrl_label)
                w = continuous_run(exp, controllers[i])
                rows = {s: r for s, r in ((reference, ref), (DEFAULT, runs[DEFAULT]))}
                witnessed.append(Witness(exp.name, ctrl_label, {
                    s: _max_dq(r.q[:, i], r.kept[i], w.q, w.kept) for s, r in rows.items()}))
        if echo is not None:
            echo(f"  {exp.name}: {len(labels)} controllers, {time.perf_counter() - t0:.0f} s")
    for s in ladder:
        for name, exp in costed.items():
            results[s].cost[name] = step_cost(exp, s, repeats=repeats)
    return ConvergenceStudy(list(results.values()), reference, check, tuple(e.name for e in exps), bound=bound,
                            witness=witnessed, seconds=time.perf_counter() - t0)


def _max_dq(q: np.ndarray, kept: int, q_ref: np.ndarray, kept_ref: int) -> float:
    rows = int(min(kept, kept_ref))
    return float(np.max(np.abs(q[:rows] - q_ref[:rows]))) if rows else float("nan")


# --- the witness outside MuJoCo ---------------------------------------------------------------
@dataclass
class ContinuousRun:
    """A closed-loop run on the continuous dynamics (:func:`continuous_run`): q, dq, u (rows, n)."""

    q: np.ndarray
    dq: np.ndarray
    u: np.ndarray
    kept: int
    failure: str | None = None


def truth_model(exp: Experiment):
    """Pinocchio's model of the plant of ``exp``: the plant's URDF (the arm's parameters, or
    ``robot.urdf``), with armature, viscous friction, gear and gravity read from the MuJoCo plant
    itself. Returns (ControllerModel, gear (n,))."""
    from jointlab.arm.params import DriveParams
    from jointlab.arm.urdf import arm_urdf
    from jointlab.experiments import models
    from jointlab.model.pinocchio_model import ControllerModel

    plant = models.plant(exp)
    m = plant.model
    extra = (m.nq != m.nv or m.nu != m.nv or m.ntendon or m.neq or np.any(m.dof_dampingpoly) or np.any(m.dof_frictionloss)
             or np.any(m.actuator_damping) or np.any(m.actuator_armature) or np.any(m.geom_contype & m.geom_conaffinity))
    if extra:
        raise ValueError(f"{exp.name}: the plant is more than a rigid chain with linear joint damping and one motor per "
                         "joint (tendons, constraints, contacts, dry friction, actuator dynamics); no continuous witness")
    gear = np.asarray(m.actuator_gear[:, 0], float)
    armature = np.asarray(m.dof_armature, float)
    drives = DriveParams(tuple(gear), tuple(np.asarray(m.dof_damping, float)), tuple(armature / gear**2))
    gravity = -float(m.opt.gravity[2])
    text = arm_urdf(exp.arm) if exp.robot is None else exp.robot.urdf.read_text()
    truth = ControllerModel.from_robot_urdf(text, drives, gravity=gravity)
    truth.model.armature = armature  # exactly the plant's, not J_m·K_r² recomputed
    return truth, gear


def continuous_run(exp: Experiment, controller, *, rtol: float = WITNESS_RTOL, atol: float = WITNESS_ATOL,
                   max_speed: float | None = None) -> ContinuousRun:
    """``controller`` on the continuous dynamics of the plant of ``exp``, as the loop runs it.

    Row k is the state at t_k = k·dt; the law (the controller's own, on a batch of one) gives the
    motor torque u_k from it, and SciPy's DOP853 (``rtol``, ``atol``) integrates
    q̈ = ABA(q, q̇, K_r u_k − F_v q̇) (Pinocchio, with the plant's armature, :func:`truth_model`)
    over [t_k, t_k + dt) with u_k held. A state not finite or faster than ``max_speed`` [rad/s]
    (default: the loop's bound) ends the run there. No MuJoCo call is made on the way.
    """
    from scipy.integrate import solve_ivp

    from jointlab.control.base import stack_setups
    from jointlab.experiments import models
    from jointlab.sim.loop import MAX_JOINT_SPEED

    max_speed = MAX_JOINT_SPEED if max_speed is None else max_speed
    truth, gear = truth_model(exp)
    n = truth.n
    dt = exp.plant.control_period
    steps = int(round(exp.duration / dt))
    rows = steps + 1
    t = np.arange(rows) * dt
    p = stack_setups([controller], [exp.reference.sample(t)], rows=rows)
    law = type(controller).law
    model, data = truth.model, truth.data
    import pinocchio as pin

    friction = np.asarray(truth.drives.viscous_friction, float)
    m = models.plant(exp).model
    limited = np.flatnonzero(m.jnt_limited)
    lo, hi = m.jnt_range[limited, 0], m.jnt_range[limited, 1]

    Q, DQ, U = (np.full((rows, n), np.nan) for _ in range(3))
    y = np.concatenate([np.asarray(exp.q0, float), np.asarray(exp.dq0, float)])
    failure = None
    for k in range(rows):
        Q[k], DQ[k] = y[:n], y[n:]
        if not np.all(np.isfinite(y)) or np.any(np.abs(y[n:]) > max_speed):
            failure = f"state left the bounded region at step {k}"
            return ContinuousRun(Q[:k], DQ[:k], U[:k], k, failure)
        if limited.size and (np.any(y[limited] <= lo) or np.any(y[limited] >= hi)):
            failure = f"a joint reached its limit at step {k} (MuJoCo's plant would apply a constraint there)"
            return ContinuousRun(Q[:k], DQ[:k], U[:k], k, failure)
        p.x[0] = y
        law(p, k, p.x, p.u)
        U[k] = p.u[0]
        if k == steps:
            break
        if p.errors or not np.all(np.isfinite(p.u)):
            failure = f"controller failed at step {k}"
            return ContinuousRun(Q[:k + 1], DQ[:k + 1], U[:k + 1], k + 1, failure)
        tau = gear * p.u[0]

        def f(_t, x, tau=tau):
            v = x[n:]
            return np.concatenate([v, pin.aba(model, data, x[:n], v, tau - friction * v)])

        sol = solve_ivp(f, (0.0, dt), y, method="DOP853", rtol=rtol, atol=atol)
        y = sol.y[:, -1].copy() if sol.success else np.full(2 * n, np.nan)
    return ContinuousRun(Q, DQ, U, rows, failure)


# --- the table --------------------------------------------------------------------------------
def format_table(result: ConvergenceStudy) -> str:
    """The ladder as aligned text: setting, max |Δq| [rad], worst case, cost ratio per model."""
    models = sorted({m for s in result.settings for m in s.cost})
    head = ["setting", "max |dq| [rad]", "worst case"] + [f"cost {m} [x Euler x1]" for m in models] + [f"<= {result.bound:g}"]
    rows = []
    for s in result.settings:
        w = s.worst
        mark = " (default)" if s.setting == DEFAULT else ""
        rows.append([label(s.setting) + mark, f"{w.max_dq:.2e}", w.case + (" (stopped early)" if w.stopped else "")]
                    + [f"{s.cost[m]:.2f}" if m in s.cost else "-" for m in models]
                    + ["yes" if s.converged(result.bound) else "no"])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths)
    lines = [fmt.format(*head), fmt.format(*("-" * w for w in widths))] + [fmt.format(*r).rstrip() for r in rows]
    return "\n".join(lines)


def format_report(result: ConvergenceStudy) -> str:
    """The table, the reference's check, the witness, the stopped runs and the verdict."""
    lines = [f"Reference: {label(result.reference)}; {len(result.experiments)} experiments: "
             f"{', '.join(result.experiments)}", "", format_table(result), ""]
    c = result.reference_check
    if c is not None:
        w = c.worst
        ok = w.max_dq <= result.bound / 100
        lines.append(f"Reference check: {label(result.reference)} against {label(c.setting)}: max |dq| {w.max_dq:.2e} rad "
                     f"({w.case}){'' if ok else ' -- NOT converged well below the bound'}")
    for w in result.witness:
        cells = ", ".join(f"{label(s)} {v:.2e} rad" for s, v in w.max_dq.items())
        lines.append(f"Witness outside MuJoCo (SciPy DOP853, rtol {WITNESS_RTOL:g}, on Pinocchio's ABA), "
                     f"{w.experiment}/{w.controller}: max |dq| against {cells}")
    for r in result.stopped:
        lines.append(f"Stopped early: {r.case}: compared over {r.rows} of {r.total_rows} rows ({r.stopped})")
    best = result.cheapest_converged()
    if best is None:
        lines.append(f"No setting of the ladder keeps max |dq| <= {result.bound:g} rad on every experiment.")
    else:
        lines.append(f"Cheapest setting with max |dq| <= {result.bound:g} rad on every experiment: {label(best.setting)} "
                     f"(max |dq| {best.max_dq:.2e} rad, {best.worst.case}; cost "
                     + ", ".join(f"{m} {v:.2f}x" for m, v in sorted(best.cost.items())) + " one Euler mj_step)")
    default = result.result(DEFAULT)
    if default is not None:
        verdict = "is that setting" if best is not None and best.setting == DEFAULT else (
            "keeps the bound" if default.converged(result.bound) else "does NOT keep the bound")
        lines.append(f"The plant's default, {label(DEFAULT)}, {verdict}.")
    lines.append(f"({result.seconds:.0f} s)")
    return "\n".join(lines)

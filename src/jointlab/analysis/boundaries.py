"""Where one feature's value turns a row unstable: predicted on the linear model, measured on MuJoCo.

A row is a controller regulating a plant to a constant pose q_d. A *feature* is one number of
the row that a sweep would vary (:data:`FEATURES`); :func:`variant` builds the row at a value of
it (the controller redesigned when its period or gains change, the plant rebuilt when its model
changes). :func:`predict_boundary` bisects the value on :func:`~jointlab.analysis.linear_loop`'s
spectral radius; :func:`measure_boundary` bisects it on short MuJoCo runs started near the rest
point and judged by :func:`~jointlab.analysis.stability`. Both return a :class:`Boundary`.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

import mujoco
import numpy as np

from jointlab import checks
from jointlab.analysis.linear import linear_loop, rest_point
from jointlab.analysis.stability import Stability, stability
from jointlab.control.base import Controller
from jointlab.errors import ConfigError
from jointlab.plant.mujoco_plant import Plant


@dataclass(frozen=True)
class Feature:
    """One number of a row: name, unit, whether it is a whole number, and the default search
    range (lo, hi) of :func:`predict_boundary` and :func:`measure_boundary`."""

    name: str
    unit: str
    integer: bool
    default_range: tuple[float, float]
    description: str


FEATURES: dict[str, Feature] = {f.name: f for f in (
    Feature("delay_periods", "periods", True, (0, 400), "plant.delay_periods: whole control periods from sample to torque"),
    Feature("control_period", "s", False, (2e-4, 0.2), "plant.control_period, the controller redesigned at it"),
    Feature("gain_scale", "x", False, (0.01, 1000.0), "the law's kp, kd (and ki) times this factor"),
    Feature("joint_stiffness", "N·m/rad", False, (10.0, 1e8), "plant.joint_stiffness of every joint (the plant's damping kept)"),
    Feature("velocity_cutoff_hz", "Hz", False, (0.1, 1e4), 'plant.velocity_cutoff_hz of the differenced speed (velocity = "difference")'),
    Feature("acceleration_cutoff_hz", "Hz", False, (0.1, 1e4), "the law's acceleration_cutoff_hz (d̂ on the measured q̈)"),
)}

#: Fewest control periods a measuring run lasts (a long period stretches its duration).
MIN_PERIODS = 200

#: Largest excursion from the rest point, in perturbations, of a measuring run judged stable.
EXCURSION = 10.0

#: Gain fields :data:`FEATURES`' gain_scale multiplies, where the gains have them.
SCALED_GAINS = ("kp", "kd", "ki")


@dataclass(frozen=True)
class Boundary:
    """A feature's stability boundary for one row.

    Attributes:
        feature, unit: what was varied. value: the boundary: the first unstable whole number for
            an integer feature, the bracket's geometric middle otherwise (None when no boundary
            lies in the range). stable_value, unstable_value: the bracket (None when none).
        found: whether the range held a boundary. how: "linear" (spectral radius of the linear
            model) or "mujoco" (runs judged by :func:`stability`).
        trials: (value, stable, spectral radius or measured growth per period) of every trial.
        note: why no boundary, or what else to know.
    """

    feature: str
    unit: str
    value: float | None
    stable_value: float | None
    unstable_value: float | None
    found: bool
    how: str
    trials: tuple[tuple[float, bool, float], ...]
    note: str = ""

    def contains(self, value: float, *, rel: float = 0.0) -> bool:
        """Whether ``value`` lies in the bracket widened by ``rel`` (a fraction) on both sides."""
        if not self.found:
            return False
        lo, hi = sorted((self.stable_value, self.unstable_value))
        return lo * (1.0 - rel) <= value <= hi * (1.0 + rel)


def feature(name: str) -> Feature:
    if name not in FEATURES:
        raise ConfigError(f"feature: unknown feature {name!r}; expected one of: {', '.join(FEATURES)}")
    return FEATURES[name]


def check_applies(controller: Controller, plant: Plant, name: str) -> None:
    """ConfigError when feature ``name`` does not apply to this controller or plant."""
    feature(name)
    if name == "gain_scale" and not any(hasattr(controller.gains, f) for f in SCALED_GAINS):
        raise ConfigError(f"feature gain_scale: does not apply to {controller.name} (its gains have none of "
                          f"{', '.join(SCALED_GAINS)})")
    if name == "acceleration_cutoff_hz" and getattr(controller, "acceleration", None) != "measured":
        raise ConfigError(f"feature acceleration_cutoff_hz: does not apply to {controller.name} "
                          '(it needs acceleration = "measured")')
    if name == "velocity_cutoff_hz" and plant.options.velocity != "difference":
        raise ConfigError('feature velocity_cutoff_hz: does not apply to this plant (it needs velocity = "difference")')
    if name == "joint_stiffness" and not plant.options.elastic:
        raise ConfigError("feature joint_stiffness: does not apply to a rigid plant (it needs plant.joint_stiffness)")
    if name == "joint_stiffness" and plant.params is None:
        raise ConfigError(f"feature {name}: rebuilds the plant, which needs a planar arm built from its parameters")


def _scaled(gains, factor: float):
    changes = {}
    for f in SCALED_GAINS:
        if hasattr(gains, f):
            v = getattr(gains, f)
            changes[f] = tuple(float(x) * factor for x in v) if isinstance(v, (list, tuple)) else float(v) * factor
    return dataclasses.replace(gains, **changes)


def variant(controller: Controller, plant: Plant, name: str, value: float, *, rebuild: bool = True) -> tuple[Controller, Plant]:
    """The row with feature ``name`` set to ``value`` (see :func:`_variant`); the design warnings
    of a redesigned controller (pp's sampling warning at long periods) are not repeated."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _variant(controller, plant, name, value, rebuild=rebuild)


def _variant(controller: Controller, plant: Plant, name: str, value: float, *, rebuild: bool = True) -> tuple[Controller, Plant]:
    """The row with feature ``name`` set to ``value``: a new controller and plant when they change.

    A new period gets a MuJoCo model at the new physics step (rebuilt from the planar arm's
    parameters, or a copy of a file plant's model with its timestep set); ``rebuild = False``
    keeps the old model (enough for the linear model, which does not read the timestep). A delay
    or a velocity filter keeps the model (the loop's chain applies them); a new spring rebuilds a
    planar arm's plant.
    """
    check_applies(controller, plant, name)
    cls, opts = type(controller), plant.options
    if name == "delay_periods":
        new = dataclasses.replace(opts, delay_periods=int(value))
    elif name == "control_period":
        substeps = max(1, int(math.ceil(float(value) / opts.physics_step - 1e-9)))
        new = dataclasses.replace(opts, control_period=float(value), substeps=substeps)
        controller = cls(controller.gains, controller.model, dt=float(value))
    elif name == "gain_scale":
        controller = cls(_scaled(controller.gains, float(value)), controller.model, dt=controller.dt)
        new = opts
    elif name == "joint_stiffness":
        return controller, Plant.from_params(plant.params, options=dataclasses.replace(opts, joint_stiffness=(float(value),)))
    elif name == "velocity_cutoff_hz":
        new = dataclasses.replace(opts, velocity_cutoff_hz=float(value))
    else:  # acceleration_cutoff_hz
        controller = cls(dataclasses.replace(controller.gains, acceleration_cutoff_hz=float(value)), controller.model,
                         dt=controller.dt)
        new = opts
    if new is opts:
        return controller, plant
    if name == "control_period" and rebuild:  # MuJoCo's timestep follows the period
        if plant.params is not None:
            return controller, Plant.from_params(plant.params, options=new)
        model = copy.copy(plant.model)
        model.opt.timestep = new.physics_step
        return controller, Plant(model=model, data=mujoco.MjData(model), options=new)
    # the delay and the velocity filter are the loop's own chain: the MuJoCo model is unchanged
    return controller, Plant(model=plant.model, data=mujoco.MjData(plant.model), params=plant.params, xml=plant.xml,
                             options=new)


def _mid(a: float, b: float) -> float:
    """The next trial between a and b of a real feature: geometric (arithmetic should an end be 0)."""
    return math.sqrt(a * b) if a > 0 and b > 0 else 0.5 * (a + b)


def bisection_steps(f: Feature, lo: float, hi: float, rel_tol: float, how: str) -> Iterator[list[float]]:
    """The bisection of feature ``f`` between ``lo`` and ``hi`` as a generator: it yields the values
    to try, a list a step (both ends first, then one midpoint a step), and is sent their verdicts,
    a ``(stable, figure, ...)`` per value; its return value (``StopIteration.value``) is the
    :class:`Boundary` found ``how`` ("linear", "mujoco").

    Geometric to a relative bracket ``rel_tol`` for real features, on whole numbers (to adjacent
    ones) for integer features. Ends that agree give a Boundary with ``found = False`` and why.
    """
    lo, hi = (int(round(lo)), int(round(hi))) if f.integer else (float(lo), float(hi))
    verdicts = yield [lo, hi]
    trials = [(float(v), bool(s[0]), float(s[1])) for v, s in zip((lo, hi), verdicts)]
    s_lo, s_hi = (bool(s[0]) for s in verdicts)
    if s_lo == s_hi:
        side = "stable" if s_lo else "unstable"
        return Boundary(f.name, f.unit, None, None, None, False, how, tuple(trials),
                        f"no boundary in range: {side} at both {lo:g} and {hi:g} {f.unit}")
    a, b = (lo, hi) if s_lo else (hi, lo)  # a stable, b unstable
    while True:
        if f.integer:
            if abs(b - a) <= 1:
                break
            m = (a + b) // 2
        else:
            if abs(b - a) <= rel_tol * min(abs(a), abs(b)):
                break
            m = _mid(a, b)
        (s_m,) = yield [m]
        trials.append((float(m), bool(s_m[0]), float(s_m[1])))
        if s_m[0]:
            a = m
        else:
            b = m
    value = float(b) if f.integer else _mid(a, b)
    return Boundary(f.name, f.unit, value, float(a), float(b), True, how, tuple(trials))


def _bisect(judge: Callable[[float], tuple[bool, float]], f: Feature, lo: float, hi: float, rel_tol: float, how: str) -> Boundary:
    """:func:`bisection_steps` with ``judge`` (value -> (stable, figure)) asked one value at a time."""
    steps = bisection_steps(f, lo, hi, rel_tol, how)
    try:
        values = next(steps)
        while True:
            values = steps.send([judge(v) for v in values])
    except StopIteration as done:
        return done.value


def _range(f: Feature, lo: float | None, hi: float | None) -> tuple[float, float]:
    lo = f.default_range[0] if lo is None else lo
    hi = f.default_range[1] if hi is None else hi
    for key, v in (("lo", lo), ("hi", hi)):
        checks.number(f"{f.name}.{key}", v, ge=0 if f.integer else None, gt=None if f.integer else 0,
                      expected=f"a finite value {'>= 0' if f.integer else '> 0'} {f.unit}")
    if lo >= hi:
        raise ConfigError(f"{f.name}: expected lo < hi, got lo = {lo!r}, hi = {hi!r}")
    return float(lo), float(hi)


def predict_boundary(controller: Controller, plant: Plant, name: str, *, q_d: Sequence[float],
                     lo: float | None = None, hi: float | None = None, rel_tol: float = 1e-3) -> Boundary:
    """The value of feature ``name`` where the linear model's spectral radius crosses 1.

    Bisection between ``lo`` and ``hi`` (the feature's default range when None) to a relative
    bracket ``rel_tol`` (adjacent whole numbers for delay_periods); each trial linearizes at that
    variant's own rest point. A range whose ends are both stable or both unstable gives a
    Boundary with ``found = False`` and the reason in ``note``.
    """
    f = feature(name)
    check_applies(controller, plant, name)
    lo, hi = _range(f, lo, hi)

    def judge(v: float) -> tuple[bool, float]:
        c, p = variant(controller, plant, name, v, rebuild=False)
        try:
            loop = linear_loop(c, p, q_d=q_d, margins=False)
        except ConfigError:  # no rest point at this value: the law cannot hold the arm
            return False, math.inf
        return loop.stable, loop.spectral_radius

    return _bisect(judge, f, lo, hi, rel_tol, "linear")


def run_row(controller: Controller, plant: Plant, *, q_d: Sequence[float], duration: float,
            perturbation: float = 0.02, transient: float = 0.5) -> tuple[Any, Stability]:
    """One short MuJoCo run of a row from its rest point moved by ``perturbation`` [rad] on every
    joint (at rest), judged by :func:`stability`: (trajectory, verdict). The run lasts
    ``duration`` [s], or :data:`MIN_PERIODS` control periods when that is longer. A run whose
    excursion from the rest point exceeds :data:`EXCURSION` times the perturbation is not stable
    (kind "growing") even when its late envelope decays: the small start grew out of the linear
    region (pp_dr's measured-q̈ loop past its cutoff bursts into large motions that calm down far
    from the linear regime and grow again)."""
    from jointlab.sim import simulate
    from jointlab.sim.references import Constant

    try:
        rest = rest_point(controller, plant, q_d).q
    except ConfigError:  # no equilibrium: the run shows what happens instead
        rest = np.asarray(q_d, float)
    duration = max(float(duration), MIN_PERIODS * plant.control_period)
    traj = simulate(plant, controller, Constant(tuple(float(v) for v in q_d)), duration=duration,
                    q0=rest + perturbation, dq0=np.zeros(plant.n))[0]
    verdict = stability(traj.t, traj.e, traj.dq, dt=plant.control_period, complete=traj.complete, transient=transient)
    if verdict.stable and perturbation > 0:
        excursion = float(np.max(np.abs(traj.q - rest))) if traj.q.size else math.inf
        if excursion > EXCURSION * abs(perturbation):  # it swelled out of the linear region, then calmed
            verdict = dataclasses.replace(verdict, stable=False, kind="growing")
    return traj, verdict


def measure_boundary(controller: Controller, plant: Plant, name: str, *, q_d: Sequence[float],
                     lo: float | None = None, hi: float | None = None, rel_tol: float = 0.02,
                     duration: float = 3.0, perturbation: float = 0.02) -> Boundary:
    """The value of feature ``name`` where MuJoCo runs of the row stop being stable.

    Bisection as :func:`predict_boundary` to a relative bracket ``rel_tol`` (2 %; adjacent whole
    numbers for delay_periods), each trial a run of ``duration`` [s] (see :func:`run_row`) judged
    by :func:`stability`; a trial's figure is the measured growth per period.
    """
    f = feature(name)
    check_applies(controller, plant, name)
    lo, hi = _range(f, lo, hi)

    def judge(v: float) -> tuple[bool, float]:
        c, p = variant(controller, plant, name, v)
        _, verdict = run_row(c, p, q_d=q_d, duration=duration, perturbation=perturbation)
        return verdict.stable, verdict.growth_per_period

    return _bisect(judge, f, lo, hi, rel_tol, "mujoco")

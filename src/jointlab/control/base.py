"""The controller interface: one law per controller, on arrays with a leading batch axis.

A controller is written once, the way a user writes one:

* a frozen dataclass of gains (:class:`Gains`), validated when the controller is built;
* the constructor, which checks the gains and designs what depends only on the controller's model
  (:class:`~jointlab.model.ControllerModel`, possibly perturbed) and the control period; the
  controller never sees the plant;
* :meth:`Controller.setup`, which precomputes, for one simulation and the whole reference, every
  array the law reads (gains, reference terms row by row, the initial value of any internal state);
* the law: the motor torque tau_m [N·m] of every simulation of a batch from the measured state,
  written into ``out``. Declared once: either a Numba kernel (:attr:`Controller.kernel`, called as
  ``kernel(k, x, out, *kernel_args(p))``, from which the default :meth:`Controller.law` is built),
  or a law of its own (a static ``law(p, k, x, out)`` that overrides the default). Whatever the
  class's ``law`` is, it is what runs: in single runs, batches and sweeps alike.

The loop (:mod:`jointlab.sim.loop`) stacks the setups of the simulations that share a controller
class into one :class:`LawParams` (constants to (B, ...), per-row arrays to (rows, B, ...)) and calls
the law once per control period for the whole batch. A single run is a batch of one: the same law
computes both, so a batch member is bit-identical to its single run.

Example: a PD on the joint error with its reference term precomputed::

    @dataclass(frozen=True)
    class MyPdGains(Gains):
        kp: float = 500.0   # [N·m/rad]
        kd: float = 100.0   # [N·m·s/rad]

    class MyPD(Controller):
        name = "my_pd"
        gains_type = MyPdGains
        per_row = ("ff",)
        kernel = kernels.affine           # out = ff[k] − G x

        @staticmethod
        def kernel_args(p):
            return p.G, p.ff

        def setup(self, ref):
            kp, kd = self.gains.kp / self.gear, self.gains.kd / self.gear
            G = np.hstack([np.diag(kp), np.diag(kd)])
            return affine_setup(G, ref.q * kp + ref.dq * kd)

A law that is more than one kernel (a model call, a branch) overrides ``law`` instead::

        @staticmethod
        def law(p, k, x, out):
            MyPD.law(p, k, x, out)        # the kernel's law, then
            out *= 0.5                    # whatever else
"""

from __future__ import annotations

import keyword
from abc import ABC
from dataclasses import asdict, dataclass, fields
from typing import Any, Callable, ClassVar, Mapping, Sequence

import numpy as np

from jointlab import checks
from jointlab.control import kernels
from jointlab.errors import ConfigError
from jointlab.model.pinocchio_model import ControllerModel

#: LawParams' own attributes (what the loop gives every law): no setup key may take these names.
LAW_PARAMS_NAMES = ("size", "n", "dt", "t", "models", "pairs", "qd", "dqd", "ddqd", "internals", "x", "u", "q", "dq",
                    "q_rows", "dq_rows", "saturated", "saturating", "live", "active", "errors", "rows", "set_live")
#: The CSV's own column prefixes (:meth:`jointlab.sim.loop.Trajectory.columns`): an internal ``s`` is
#: logged as ``s1..sn``, so none may take these names.
CSV_NAMES = ("t", "q", "dq", "qd", "dqd", "e", "u", "tau", "q_meas", "dq_meas", "u_cmd", "q_motor", "dq_motor", "saturated")
#: Names a setup key or an internal may not take.
RESERVED_NAMES = frozenset(LAW_PARAMS_NAMES) | frozenset(CSV_NAMES)

#: What a law or a model call may raise that ends only the runs it was computing.
CONTROLLER_ERRORS = (ArithmeticError, np.linalg.LinAlgError, ValueError, RuntimeError)


def per_joint(field: str, value: Any, n: int, *, minimum: float = 0.0, strict: bool = False) -> np.ndarray:
    """A gain given as one number or one per joint, as an (n,) float array, range-checked
    (:func:`jointlab.checks.per_joint`).

    ``strict`` demands value > minimum, else value >= minimum.
    """
    return checks.per_joint(field, value, n, gt=minimum if strict else None, ge=None if strict else minimum)


def check_flag(field: str, value: Any) -> bool:
    """A true/false gain; ConfigError naming the field otherwise (:func:`jointlab.checks.flag`)."""
    return checks.flag(field, value)


@dataclass(frozen=True)
class Gains:
    """Base of every controller's gains record (frozen; validated when the controller is built)."""

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, where: str) -> "Gains":
        """Build from a table of an experiment file, refusing unknown keys with their path."""
        checks.known_keys(where, data, [f.name for f in fields(cls)], what="gain", none="no gains")
        try:
            return cls(**dict(data))
        except TypeError as exc:  # pragma: no cover - all fields have defaults
            raise ConfigError(f"{where}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class LawParams:
    """What a law reads for a batch of B simulations of one controller class.

    Attributes:
        size: B, the number of simulations. n: joints.
        dt: control period [s]. t: the time of each row [s], (rows,).
        models: the B controller models (Pinocchio), for model-based terms.
        qd, dqd, ddqd: the reference [rad, rad/s, rad/s²], (rows, B, n) (a broadcast view when the
            simulations share one reference).
        internals: the logged internals by name, (B, n) arrays the law overwrites each period.
        x, u: the law's input (B, 2n) and output (B, n): the same arrays every period, so
            ``prepare`` may make views of them; q and dq are the (B, n) views of x.
        saturated: (B, n) bool, where the drive limited the previous period's torque (all False on
            a plant without torque limits); saturating: whether any did (a cheap test for laws with
            an integrator, which hold it there: no wind-up).
        live: (B,) bool, which simulations still run (model loops skip the others).
        errors: simulation index -> message, for model calls that raised (filled by :func:`each_model`).
        <key>: every array :meth:`Controller.setup` returned (the class's ``setup_keys``), stacked
            over the batch: (B, ...) for constants, (rows, B, ...) for the keys it lists in ``per_row``.

    ``prepare`` may add attributes of its own (views, flags); neither it nor a setup key may take one
    of the names above (:data:`RESERVED_NAMES`).
    """

    def __init__(self, *, size: int, n: int, dt: float, models: Sequence[ControllerModel]):
        self.size, self.n, self.dt = size, n, dt
        self.models = list(models)
        self.pairs = [(m.model, m.data) for m in self.models]  # Pinocchio (model, data) per simulation
        self.live = np.ones(size, dtype=bool)
        self.active: list[int] = list(range(size))
        self.errors: dict[int, str] = {}
        self.internals: dict[str, np.ndarray] = {}
        #: where the drive limited the previous period's torque (all False on a plant without limits)
        self.saturated: np.ndarray = np.zeros((size, n), dtype=bool)
        self.saturating = False

    def rows(self, arr: np.ndarray) -> list[np.ndarray]:
        """Row views arr[i] of a (B, ...) array that stays the same object (for :func:`each_model`)."""
        return [arr[i] for i in range(self.size)]

    def set_live(self, live: np.ndarray) -> None:
        """Mark which simulations still run."""
        self.live[:] = live
        self.active = [int(i) for i in np.flatnonzero(live)]


class Controller(ABC):
    """One controller of one simulation: gains checked and designed on its model, and its law.

    Signs and units: SI; the tracking error is e = q_d − q [rad] (positive when the joint is behind
    its reference), ė = q̇_d − q̇; the law writes the *motor* torque tau_m = tau / K_r [N·m]
    (``self.gear`` is K_r). Life cycle: the constructor (gains checked, designs on ``model``, ``dt``),
    :meth:`setup` per simulation and reference, :meth:`prepare` once per stacked batch, then
    :meth:`law` every control period on (B, n) arrays; docs/controllers.md is the author's guide,
    :mod:`jointlab.control.model_helpers` the model terms a law calls (M̂v, Ĉv, ĝ, F̂_v v).

    Subclasses set :attr:`name`, :attr:`gains_type`, optionally :attr:`internal_names` and
    :attr:`per_row`, implement :meth:`setup`, and give their law once: a :attr:`kernel` with its
    :meth:`kernel_args`, or a static :meth:`law` of their own.
    """

    #: Name used on the command line and in experiment files.
    name: ClassVar[str]
    #: The gains record this controller takes.
    gains_type: ClassVar[type[Gains]]
    #: Names of the internals it logs, each a (B, n) array of ``LawParams.internals``.
    internal_names: ClassVar[tuple[str, ...]] = ()
    #: Keys of :meth:`setup`'s result that hold one row per control step.
    per_row: ClassVar[tuple[str, ...]] = ()
    #: The keys :meth:`setup` returns (each becomes an attribute of :class:`LawParams`): identifiers
    #: outside :data:`RESERVED_NAMES`. None (undeclared) takes the keys setup returns, checked the same way.
    setup_keys: ClassVar[tuple[str, ...] | None] = None

    #: The law's Numba kernel (:mod:`jointlab.control.kernels`), called as
    #: ``kernel(k, x, out, *kernel_args(p))``; None for a class that writes its own :meth:`law`.
    kernel: ClassVar[Callable[..., None] | None] = None

    @staticmethod
    def kernel_args(p: LawParams) -> tuple:
        """The kernel's arguments after (k, x, out), read from ``p`` each period (the default: none)."""
        return ()

    @staticmethod
    def prepare(p: LawParams) -> None:
        """Optional, once per batch after the setups are stacked: views or derived arrays of ``p``
        that the law would otherwise rebuild every period (the default makes none)."""

    def __init__(self, gains: Gains, model: ControllerModel, *, dt: float):
        check_law(type(self))
        check_names(type(self))
        checks.instance(self.name, gains, self.gains_type, f"gains of type {self.gains_type.__name__}")
        dt = checks.number("dt", dt, gt=0, expected="a control period > 0 s")
        self.gains = gains
        self.model = model
        self.dt = float(dt)
        self.n = model.n
        self.gear = model.gear_ratios
        #: the latest internals of a :meth:`compute` call, by name, shape (n,)
        self.internals: dict[str, np.ndarray] = {k: np.zeros(self.n) for k in self.internal_names}

    def setup(self, ref: Any) -> dict[str, np.ndarray]:
        """Arrays the law reads, for this simulation and the reference ``ref`` of the whole run.

        ``ref`` is a :class:`~jointlab.sim.references.ReferenceSamples`, one row per control step.
        Keys listed in :attr:`per_row` hold (rows, ...) arrays; the others are constants. Arrays the
        law updates in place (an integrator) start here at their initial value. The default is none.
        """
        return {}

    @classmethod
    def law(cls, p: LawParams, k: int, x: np.ndarray, out: np.ndarray) -> None:
        """Motor torque tau_m [N·m] of row ``k`` into ``out`` (B, n), for every simulation.

        ``x`` is the measured state (q [rad], q̇ [rad/s]) of shape (B, 2n); ``p`` holds the stacked
        setups, the reference and the models. Internals are written into ``p.internals``. The
        default is the class's kernel, ``cls.kernel(k, x, out, *cls.kernel_args(p))``; a subclass
        may override it with a static ``law(p, k, x, out)``, which then runs everywhere.
        """
        cls.kernel(k, x, out, *cls.kernel_args(p))

    def compute(
        self, t: float, q: np.ndarray, dq: np.ndarray, qd: np.ndarray, dqd: np.ndarray, ddqd: np.ndarray
    ) -> np.ndarray:
        """The law at one instant, from a fresh start (integrators at their initial value).

        Motor torque tau_m [N·m], shape (n,), for joint state (q [rad], q̇ [rad/s]) and reference
        (q_d, q̇_d, q̈_d) at time ``t`` [s]; the internals are left in :attr:`internals`. It runs
        :meth:`setup` on a one-row reference and :meth:`law` on a batch of one.
        """
        from jointlab.sim.references import ReferenceSamples

        row = lambda a: np.asarray(a, dtype=float).reshape(1, self.n)  # noqa: E731
        ref = ReferenceSamples(t=np.array([float(t)]), q=row(qd), dq=row(dqd), ddq=row(ddqd))
        p = stack_setups([self], [ref], rows=1)
        p.x[:] = np.concatenate([row(q), row(dq)], axis=1)
        out = p.u
        type(self).law(p, 0, p.x, out)
        if p.errors:
            raise RuntimeError(p.errors[0])
        for name in self.internal_names:
            self.internals[name][:] = p.internals[name][0]
        return out[0].copy()

    def describe(self) -> dict[str, Any]:
        """What the metadata records about this controller: gains and any designed matrices."""
        return {"controller": self.name, "gains": self.gains.to_dict()}


def gives_law(cls: type) -> bool:
    """Whether a controller class gives its law: a ``kernel``, or a ``law`` of its own."""
    return cls.kernel is not None or getattr(cls.law, "__func__", None) is not Controller.law.__func__


def check_law(cls: type) -> None:
    """A controller class must give its law: a ``kernel`` or a ``law`` of its own; ConfigError otherwise."""
    if not gives_law(cls):
        raise ConfigError(f"{getattr(cls, 'name', cls.__name__)}: {cls.__qualname__} gives no law; expected a kernel "
                          "(kernel = a Numba function, with kernel_args(p)) or a static law(p, k, x, out)")


def _check_name(cls: type, what: str, key: Any) -> None:
    name = getattr(cls, "name", cls.__name__)
    if not isinstance(key, str) or not key.isidentifier() or keyword.iskeyword(key):
        raise ConfigError(f"{name}: {what} {key!r} is not a Python name; expected an identifier such as 'gain'")
    if key in RESERVED_NAMES:
        owner = "LawParams' own attribute" if key in LAW_PARAMS_NAMES else "a column of the run's CSV"
        raise ConfigError(f"{name}: {what} {key!r} is reserved ({owner}); expected another name, none of: "
                          f"{', '.join(sorted(RESERVED_NAMES))}")


def check_names(cls: type) -> None:
    """The class's declared setup keys, per-row keys and internals are Python names outside
    :data:`RESERVED_NAMES` (per-row keys among the setup keys); one-line ConfigError otherwise."""
    name = getattr(cls, "name", cls.__name__)
    for key in cls.setup_keys or ():
        _check_name(cls, "setup key", key)
    for key in cls.internal_names:
        _check_name(cls, "internal", key)
    if cls.setup_keys is not None:
        for key in cls.per_row:
            if key not in cls.setup_keys:
                raise ConfigError(f"{name}: per_row key {key!r} is not a setup key; expected one of: "
                                  f"{', '.join(cls.setup_keys) or 'none (setup_keys is empty)'}")


def _check_setup(cls: type, i: int, keys: list[str]) -> None:
    """Simulation ``i``'s setup returned ``keys``: the declared ones, or (undeclared) valid names."""
    if cls.setup_keys is None:
        for key in keys:
            _check_name(cls, "setup key", key)
    elif sorted(keys) != sorted(cls.setup_keys):
        raise ConfigError(f"{cls.name}: setup of simulation {i} returned keys {sorted(keys)}; expected its setup_keys "
                          f"{sorted(cls.setup_keys)}")


def _check_prepare(cls: type, p: "LawParams", before: dict[str, Any]) -> None:
    """``prepare`` may add attributes to ``p`` but not rebind the loop's own."""
    for key, value in before.items():
        if getattr(p, key, None) is not value:
            raise ConfigError(f"{cls.name}: prepare rebound {key!r}, LawParams' own attribute; expected a new name "
                              "for what it derives")


def stack_setups(controllers: Sequence[Controller], refs: Sequence[Any], *, rows: int,
                 x: np.ndarray | None = None, u: np.ndarray | None = None,
                 internals: Mapping[str, np.ndarray] | None = None) -> LawParams:
    """One :class:`LawParams` for controllers of one class, each with its reference samples.

    ``refs`` is one reference for all or one per controller (each with ``rows`` rows); ``x`` (B, 2n)
    and ``u`` (B, n) are the buffers the loop will pass to the law, ``internals`` the (B, n)
    buffers of its internals by name (new ones when None: the loop passes views of its row buffer,
    so what the law writes there is logged with the row).
    """
    cls = type(controllers[0])
    size, n = len(controllers), controllers[0].n
    p = LawParams(size=size, n=n, dt=controllers[0].dt, models=[c.model for c in controllers])
    shared = len(refs) == 1
    setups = [c.setup(refs[0] if shared else refs[i]) for i, c in enumerate(controllers)]
    keys = list(setups[0])
    for i, s in enumerate(setups):
        _check_setup(cls, i, list(s))
        if list(s) != keys:
            raise ConfigError(f"{cls.name}: setup of simulation {i} gave keys {sorted(s)}, the first gave {sorted(keys)}")
    for key in keys:
        arrays = [np.asarray(s[key]) for s in setups]
        axis = 1 if key in cls.per_row else 0
        setattr(p, key, np.ascontiguousarray(np.stack(arrays, axis=axis)))
    p.t = np.asarray(refs[0].t, dtype=float)
    for name, attr in (("qd", "q"), ("dqd", "dq"), ("ddqd", "ddq")):
        arr = np.stack([getattr(r, attr) for r in refs], axis=1)  # (rows, 1 or B, n)
        setattr(p, name, np.broadcast_to(arr, (rows, size, n)))
    p.internals = {name: np.zeros((size, n)) for name in cls.internal_names}
    if internals is not None:  # the loop's row buffer: start its views at zero too
        for name in cls.internal_names:
            internals[name][...] = 0.0
            p.internals[name] = internals[name]
    p.x = np.zeros((size, 2 * n)) if x is None else x
    p.u = np.zeros((size, n)) if u is None else u
    p.q, p.dq = p.x[:, :n], p.x[:, n:]
    p.q_rows, p.dq_rows = p.rows(p.q), p.rows(p.dq)
    before = {key: getattr(p, key) for key in LAW_PARAMS_NAMES if key in vars(p)}
    cls.prepare(p)
    _check_prepare(cls, p, before)
    return p


# --- building blocks of the built-in laws ------------------------------------------------------
def affine_setup(G: np.ndarray, ff: np.ndarray) -> dict[str, np.ndarray]:
    """Setup arrays of tau_m = ff[k] − G·x: ``G`` (m, 2n) on x = (q, q̇), ``ff`` (rows, m)."""
    return {"G": np.asarray(G, dtype=float), "ff": np.asarray(ff, dtype=float)}


def affine(p: LawParams, k: int, x: np.ndarray, out: np.ndarray) -> None:
    """out = ff[k] − G·x for every simulation (one compiled call, :func:`kernels.affine`).

    Needs the keys of :func:`affine_setup` (``ff`` listed in ``per_row``); ``out`` is (B, m).
    """
    kernels.affine(k, x, out, p.G, p.ff)


def each_model(p: LawParams, fn: Callable[..., np.ndarray], out: np.ndarray, *arrays: np.ndarray) -> None:
    """out[i] = fn(model_i, data_i, *(a[i] for a in arrays)) for every live simulation i.

    ``fn`` is a Pinocchio algorithm (``pin.rnea``, ``pin.computeGeneralizedGravity``, ...) or any
    function ``fn(model, data, *rows)`` returning an (n,) array, taking as many (n,) arrays as
    ``arrays`` gives (any number); each of ``arrays`` is a (B, n) array or a list of its B row views
    (``p.q_rows``, ``p.dq_rows`` or :meth:`LawParams.rows` of a buffer: cheaper, no view per call). A call that raises ends only simulation i: its row becomes NaN and
    ``p.errors[i]`` says why.
    """
    pairs = p.pairs
    try:
        count = len(arrays)
        if p.size == 1 and p.active:  # a single run: no loop
            model, data = pairs[0]
            if count == 3:
                out[0] = fn(model, data, arrays[0][0], arrays[1][0], arrays[2][0])
            elif count == 1:
                out[0] = fn(model, data, arrays[0][0])
            else:
                out[0] = fn(model, data, *(arr[0] for arr in arrays))
            return
        if count == 3:
            a, b, c = arrays
            for i in p.active:
                model, data = pairs[i]
                out[i] = fn(model, data, a[i], b[i], c[i])
        elif count == 1:
            a = arrays[0]
            for i in p.active:
                model, data = pairs[i]
                out[i] = fn(model, data, a[i])
        elif count == 2:
            a, b = arrays
            for i in p.active:
                model, data = pairs[i]
                out[i] = fn(model, data, a[i], b[i])
        else:
            for i in p.active:
                model, data = pairs[i]
                out[i] = fn(model, data, *(arr[i] for arr in arrays))
    except CONTROLLER_ERRORS:
        _each_model_guarded(p, fn, out, arrays)


def _each_model_guarded(p: LawParams, fn, out: np.ndarray, arrays) -> None:
    """:func:`each_model` again, one simulation at a time, confining each error to its simulation."""
    for i in p.active:
        model, data = p.pairs[i]
        try:
            out[i] = fn(model, data, *(arr[i] for arr in arrays))
        except CONTROLLER_ERRORS as exc:
            p.errors[i] = f"{type(exc).__name__}: {exc}"
            out[i] = np.nan

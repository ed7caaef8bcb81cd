"""Every controller of jointlab, by the name used on the command line and in experiment files.

A controller's ``type`` (in a file, or given to :func:`make_controller`) is one of four things, all
leading to a :class:`~jointlab.control.base.Controller` subclass:

* a built-in name, a key of :data:`REGISTRY` (``"pd"``, ``"fbl"``, ...);
* ``"module:Class"``: ``module`` imported from the experiment file's folder first (a module or a
  package there), else from the Python path, and its attribute ``Class`` (dotted for a nested one);
* the name of an entry point of the group ``jointlab.controllers`` of an installed package
  (``[project.entry-points."jointlab.controllers"] my_ct = "mypkg.laws:ComputedTorque"``);
* in Python, the class itself.

Every failure (a module that does not import, a missing attribute, a class that is not a
controller) is one :class:`~jointlab.errors.ConfigError` line naming the key (``where``). The
folder searched first travels with the name (:class:`ControllerType`, a ``str``), so a sweep's
worker process imports the module from the same place.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import importlib.machinery
import importlib.metadata
import importlib.util
import inspect
import sys
from pathlib import Path
from typing import Any, Mapping, Sequence

from jointlab import checks
from jointlab.control.base import Controller, Gains, check_names, gives_law, per_joint
from jointlab.control.fbl import FeedbackLinearization
from jointlab.control.lqr import LQR
from jointlab.control.open_loop import ModelCompensation, ZeroTorque
from jointlab.control.pd import PD
from jointlab.control.pd_g import PDGravity
from jointlab.control.pid import PID
from jointlab.control.pp import PolePlacement
from jointlab.control.pp_dr import PolePlacementDR
from jointlab.control.pp_sm import PolePlacementSM
from jointlab.errors import ConfigError
from jointlab.model.pinocchio_model import ControllerModel

REGISTRY: dict[str, type[Controller]] = {
    cls.name: cls
    for cls in (
        FeedbackLinearization,
        PD,
        PID,
        PDGravity,
        PolePlacement,
        PolePlacementDR,
        PolePlacementSM,
        LQR,
        ModelCompensation,
        ZeroTorque,
    )
}


#: The entry-point group installed packages name their controllers in.
ENTRY_POINT_GROUP = "jointlab.controllers"

#: Classes loaded from entry points, by name (loaded once per process).
_ENTRY_POINT_CLASSES: dict[str, type[Controller]] = {}


class ControllerType(str):
    """A controller's ``type`` as written (``"pd"``, ``"module:Class"``, an entry-point name) that
    also carries the folders searched first for ``module`` (the experiment file's folder).

    It compares, hashes, prints and serializes as the plain string; pickling keeps ``search`` (so
    a sweep's worker finds the module in the same folder) but not ``resolved``, the class given
    directly in Python, which a worker finds again through its ``module:Class`` name.
    """

    search: tuple[str, ...]
    resolved: type[Controller] | None

    def __new__(cls, text: str, *, search: Sequence[str | Path] = (), resolved: type[Controller] | None = None):
        obj = super().__new__(cls, text)
        obj.search = tuple(str(s) for s in search)
        obj.resolved = resolved
        return obj

    def __reduce__(self):
        return (_controller_type, (str(self), self.search))


def _controller_type(text: str, search: tuple[str, ...]) -> ControllerType:
    return ControllerType(text, search=search)


def controller_type(value: Any, *, beside: str | Path | None = None) -> Any:
    """The ``type`` of a file's controller, ready for :func:`controller_class`: a ``module:Class``
    string becomes a :class:`ControllerType` that looks in ``beside`` (the file's folder) first;
    a class becomes a :class:`ControllerType` named ``module:Class`` holding it; others unchanged."""
    if isinstance(value, type):
        return ControllerType(f"{value.__module__}:{value.__qualname__}", resolved=value)
    if isinstance(value, str) and not isinstance(value, ControllerType) and ":" in value:
        return ControllerType(value, search=() if beside is None else (Path(beside),))
    return value


def check_controller_class(obj: Any, *, where: str = "controller", what: str | None = None) -> type[Controller]:
    """``obj`` if it is a concrete :class:`Controller` subclass with a ``name`` and a frozen
    :class:`Gains` dataclass as ``gains_type``; a one-line ConfigError naming ``where`` otherwise."""
    what = what or (getattr(obj, "__qualname__", None) or repr(obj))
    if not (isinstance(obj, type) and issubclass(obj, Controller)):
        raise ConfigError(f"{where}: {what} is not a controller (a subclass of jointlab.control.Controller), got {type(obj).__name__}")
    if inspect.isabstract(obj):
        missing = ", ".join(sorted(obj.__abstractmethods__))
        raise ConfigError(f"{where}: {what} does not implement {missing} (a static law(p, k, x, out))")
    if not gives_law(obj):
        raise ConfigError(f"{where}: {what} does not implement law (a kernel with kernel_args(p), or a static law(p, k, x, out))")
    name = getattr(obj, "name", None)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{where}: {what} has no name; set the class attribute name = \"...\"")
    gains = getattr(obj, "gains_type", None)
    if not (isinstance(gains, type) and issubclass(gains, Gains) and dataclasses.is_dataclass(gains)):
        raise ConfigError(f"{where}: {what}.gains_type must be a Gains dataclass, got {gains!r}")
    with checks.under(where):
        check_names(obj)
    return obj


#: After how long an import of a user's module says it is still running [s].
IMPORT_NOTICE_AFTER = 3.0


def _shadowed(top: str, origin: str | None) -> str | None:
    """What a user's module ``top`` (file ``origin``, beside the experiment file) would hide if
    imported under its name: a built-in or standard-library module, or another file of that name on
    the Python path (``control`` is python-control's); None when it hides nothing."""
    if top in sys.builtin_module_names or top in getattr(sys, "stdlib_module_names", ()):
        return f"the standard library's module {top!r}"
    if top == "jointlab":
        return "jointlab itself"
    other = importlib.machinery.PathFinder.find_spec(top, [p for p in sys.path if p])
    here = Path(origin).resolve() if origin else None
    if other is not None and other.origin and here is not None and Path(other.origin).resolve() != here:
        return f"the installed module {top!r} ({other.origin})"
    return None


@contextlib.contextmanager
def _slow_notice(module: str, origin: str | None = None):
    """If the block (a user's module being imported) takes longer than :data:`IMPORT_NOTICE_AFTER`,
    say once on stderr that it is still importing (a module that loops at import; Ctrl-C ends it)."""
    import threading

    where = f" ({origin})" if origin else ""
    timer = threading.Timer(IMPORT_NOTICE_AFTER, lambda: print(
        f"jointlab: still importing module {module!r}{where} after {IMPORT_NOTICE_AFTER:g} s; Ctrl-C stops it",
        file=sys.stderr, flush=True))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def _import_module(module: str, search: Sequence[str]):
    """``module``, its top-level package found in ``search`` first, else on the Python path.

    A module beside the file named like a standard-library or installed module is refused (it would
    replace that module for every later import, e.g. python-control's ``control``)."""
    top = module.partition(".")[0]
    for folder in search:
        spec = importlib.machinery.PathFinder.find_spec(top, [folder])
        if spec is None or spec.loader is None:
            continue
        cached = sys.modules.get(top)
        was = getattr(cached, "__file__", None) if cached is not None else None
        if cached is not None and not (was and spec.origin and Path(was).resolve() != Path(spec.origin).resolve()):
            break  # this very file is imported already
        hidden = _shadowed(top, spec.origin)
        if hidden is not None:
            raise ConfigError(f"module {top!r} beside the file ({spec.origin}) has the name of {hidden}; importing "
                              f"it would replace that module for all of jointlab: rename it")
        # first import, or another file of the same name beside another experiment: this one is
        # meant (classes resolved from the other keep their own module)
        for name in [m for m in sys.modules if m == top or m.startswith(top + ".")]:
            sys.modules.pop(name)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[top] = mod
        try:
            with _slow_notice(module, spec.origin):
                spec.loader.exec_module(mod)
        except BaseException:
            sys.modules.pop(top, None)
            raise
        break
    return _import_on_path(module)


def _import_on_path(module: str):
    """``importlib.import_module(module)``, saying on stderr if the import is slow."""
    if module in sys.modules:
        return importlib.import_module(module)
    with _slow_notice(module):
        return importlib.import_module(module)


def _module_roots(module: str, search: Sequence[str]) -> list[Path]:
    """Where a user's module lives (for its frames in error reports): its file or package folder."""
    top = module.partition(".")[0]
    roots = []
    for folders in [list(search), [p for p in sys.path if p]]:
        spec = importlib.machinery.PathFinder.find_spec(top, folders)
        if spec is not None and spec.origin:
            origin = Path(spec.origin).resolve()
            roots.append(origin.parent if origin.name == "__init__.py" else origin)
            break
    return roots


def _from_module(text: str, search: Sequence[str], where: str) -> type[Controller]:
    from jointlab.usercode import USER_ERRORS, user_code_error

    module, _, attr = text.partition(":")
    parts = module.split(".") + attr.split(".")
    if not all(p.isidentifier() for p in parts):
        raise ConfigError(f"{where}: expected module:Class (Python names, e.g. my_laws:ComputedTorque), got {text!r}")
    try:
        mod = _import_module(module, search)
    except ConfigError as exc:  # jointlab's own refusal (a shadowing module), before USER_ERRORS below
        raise ConfigError(f"{where}: {exc}") from None
    except ModuleNotFoundError as exc:
        if exc.name is not None and exc.name != module and not module.startswith(exc.name + "."):
            raise user_code_error(exc, where=where, what=f"importing module {module!r} of {text!r}",
                                  roots=_module_roots(module, search)) from None
        looked = (f"in {', '.join(search)} (beside the file), then " if search else "") + "on the Python path"
        raise ConfigError(f"{where}: cannot import module {module!r} of {text!r} ({exc}); looked {looked}") from None
    except USER_ERRORS as exc:  # any error in the user's module, SystemExit included
        raise user_code_error(exc, where=where, what=f"importing module {module!r} of {text!r}",
                              roots=_module_roots(module, search)) from None
    obj: Any = mod
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ConfigError(f"{where}: module {module!r} has no {attr!r}")
        obj = getattr(obj, part)
    return check_controller_class(obj, where=where, what=text)


def entry_point_names() -> list[str]:
    """Names of the controllers installed packages declare (group ``jointlab.controllers``)."""
    return sorted({ep.name for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)})


def _from_entry_point(name: str, where: str) -> type[Controller] | None:
    if name in _ENTRY_POINT_CLASSES:
        return _ENTRY_POINT_CLASSES[name]
    found = [ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP) if ep.name == name]
    if not found:
        return None
    ep = found[0]
    dist = getattr(getattr(ep, "dist", None), "name", None) or "an installed package"
    from jointlab.usercode import USER_ERRORS, user_code_error

    try:
        obj = ep.load()
    except USER_ERRORS as exc:  # SystemExit included
        module = ep.value.partition(":")[0].strip()
        raise user_code_error(exc, where=where, what=f"entry point {name!r} of {dist} ({ep.value})",
                              roots=_module_roots(module, ()), verb="failed to load") from None
    cls = check_controller_class(obj, where=where, what=f"entry point {name!r} of {dist} ({ep.value})")
    _ENTRY_POINT_CLASSES[name] = cls
    return cls


def controller_class(name: Any, *, where: str = "controller") -> type[Controller]:
    """The controller class a ``type`` names: a built-in, ``module:Class``, an entry point, or a class.

    Parameters
    ----------
    name : str, ControllerType or type
        What a file's ``type`` says (see the module's docstring), or a Controller subclass.
    where : str
        The key path named in errors (``controllers[0].type``).

    Returns
    -------
    type
        A concrete :class:`Controller` subclass.

    Raises
    ------
    ConfigError
        One line naming ``where``: an unknown name (listing the names that exist), a module that
        does not import, a class that is not a controller.

    Examples
    --------
    >>> controller_class("pd").__name__
    'PD'
    >>> controller_class("jointlab.control.pd:PD").name
    'pd'
    """
    if isinstance(name, type):
        return check_controller_class(name, where=where)
    resolved = getattr(name, "resolved", None)
    if resolved is not None:
        return check_controller_class(resolved, where=where, what=str(name))
    if not isinstance(name, str):
        checks.refuse(where, "a controller name (a string)", name)
    if name in REGISTRY:
        return REGISTRY[name]
    if ":" in name:
        return _from_module(name, getattr(name, "search", ()), where)
    cls = _from_entry_point(name, where)
    if cls is not None:
        return cls
    known = list(REGISTRY) + [n for n in entry_point_names() if n not in REGISTRY]
    raise ConfigError(f"{where}: unknown controller {name!r}; expected one of: {', '.join(known)} (or module:Class)")


def make_controller(
    name: Any, gains: Mapping[str, Any] | Gains | None, model: ControllerModel, *, dt: float, where: str | None = None
) -> Controller:
    """Build controller ``name`` (anything :func:`controller_class` takes) with ``gains`` (a record
    or a file's table; None for the defaults) on ``model``, with control period ``dt`` [s]."""
    where = where or (name.__name__ if isinstance(name, type) else str(name))
    cls = controller_class(name, where=where)
    if gains is None:
        gains = cls.gains_type()
    elif not isinstance(gains, Gains):
        gains = cls.gains_type.from_mapping(gains, where=where)
    with checks.under(where, once=True):
        return cls(gains, model, dt=dt)


__all__ = [
    "ENTRY_POINT_GROUP",
    "REGISTRY",
    "Controller",
    "ControllerType",
    "Gains",
    "check_controller_class",
    "controller_class",
    "controller_type",
    "entry_point_names",
    "make_controller",
    "per_joint",
]

"""The schema's building blocks: value types, the section base class, and the one place where a
pydantic ``ValidationError`` becomes jointlab's one-line :class:`~jointlab.errors.ConfigError`.

Every value type is an ``Annotated`` type whose validator runs *before* pydantic's own (so that
nothing is coerced: ``true`` is not a number, ``2.0`` is not a whole number, a string is not a
list) and raises a :class:`PydanticCustomError` whose message is today's ``<what> (<expected>)``
text, ``expected ..., got <value>``. :func:`validate` turns the first error into
``<key path>: <message>``, the key path dotted (``controllers[0].type``, ``plant.payload.mass``).

Context: the validators read three optional keys of the validation context:

* ``n``: the arm's joint count; per-joint vectors check their length against it (absent in the
  first pass, before the arm is known);
* ``base``: the folder that relative paths are resolved against (the file's own folder);
* ``control_period``: the control period [s], for bounds that depend on it.

Each type carries a :class:`Doc` record (type, unit, bounds) that :mod:`jointlab.schema.docs`
reads to write ``docs/files.md``.
"""

from __future__ import annotations

import re
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Mapping

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, ValidationError, ValidationInfo, model_validator
from pydantic_core import PydanticCustomError

# the one definition of each rule (re-exported: is_number, is_whole and shown are imported from here too)
from jointlab.checks import FLAG_TYPES, is_number, is_whole, judge_number, judge_whole, shown  # noqa: F401
from jointlab.errors import ConfigError

#: Names that are safe as file and folder names (no separator, no '..', no leading dot).
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
#: Seeds of every generator jointlab draws from (mismatch, noise, excitation, identification,
#: sweeps): NumPy's ``default_rng`` takes any whole number >= 0; the bound keeps a seed a signed
#: 64-bit integer, which every table column (CSV, Parquet) holds exactly.
SEED_MAX = 2**63 - 1
#: Longest per-joint or value list a file may hold (far above any arm: MuJoCo nests one body per
#: link and jointlab refuses arms over 100 links).
MAX_LIST = 100_000


@dataclass(frozen=True)
class Doc:
    """What ``docs/files.md`` says of a value type: its kind, unit and bounds (text)."""

    type: str
    unit: str = ""
    bounds: str = ""


def fail(message: str, **extra: Any) -> typing.NoReturn:
    """Raise the schema's one error type with ``message`` (``expected ..., got ...``);
    ``key=`` names a key below the current location (an unknown key of a table)."""
    raise PydanticCustomError("jointlab", "{message}", {"message": message, **extra})


def _context(info: ValidationInfo | Mapping[str, Any] | None) -> Mapping[str, Any]:
    if isinstance(info, Mapping):
        return info
    return (info.context if info is not None else None) or {}


def check_number(value: Any, *, gt: float | None = None, ge: float | None = None, le: float | None = None,
                 expected: str | None = None, finite: bool = True) -> float:
    """``value`` as a float, or :func:`fail` with today's message (``expected a number``, ``a finite
    number``, ``a value > gt``, ``>= ge``, ``<= le``; ``expected`` replaces all of them): the rule of
    :func:`jointlab.checks.judge_number`, which the Python API's checks share."""
    out, problem = judge_number(value, gt=gt, ge=ge, le=le, expected=expected, finite=finite)
    if problem is not None:
        fail(f"expected {problem}, got {shown(value)}")
    return out


def _bounds(gt=None, ge=None, le=None) -> str:
    parts = ([f"> {gt:g}"] if gt is not None else []) + ([f">= {ge:g}"] if ge is not None else []) + (
        [f"<= {le:g}"] if le is not None else [])
    return ", ".join(parts)


def Number(*, gt: float | None = None, ge: float | None = None, le: float | None = None, unit: str = "",
           expected: str | None = None) -> Any:
    """A finite real number (Python or NumPy, not a bool) within the bounds."""
    return Annotated[float, BeforeValidator(lambda v: check_number(v, gt=gt, ge=ge, le=le, expected=expected)),
                     Doc("number", unit, _bounds(gt, ge, le))]


def check_whole(value: Any, lo: int, hi: int | None, expected: str | None = None) -> int:
    problem = judge_whole(value, lo=lo, hi=hi, expected=expected)
    if problem is not None:
        fail(f"expected {problem}, got {shown(value)}")
    return int(value)


def Whole(lo: int, hi: int | None = None, *, unit: str = "", expected: str | None = None) -> Any:
    """A whole number from ``lo`` to ``hi`` (Python or NumPy integer; not a bool, not 2.0)."""
    return Annotated[int, BeforeValidator(lambda v: check_whole(v, lo, hi, expected)),
                     Doc("whole number", unit, f">= {lo}" if hi is None else f"{lo} to {hi}")]


def check_seed(value: Any) -> int:
    return check_whole(value, 0, SEED_MAX, "a whole number >= 0 (at most 2**63 - 1)")


#: The seed of a generator: the same bounds in every file kind.
Seed = Annotated[int, BeforeValidator(check_seed), Doc("whole number", "", "0 to 2**63 - 1")]


def check_flag(value: Any) -> bool:
    if not isinstance(value, FLAG_TYPES):
        fail(f"expected true or false, got {shown(value)}")
    return bool(value)


Flag = Annotated[bool, BeforeValidator(check_flag), Doc("true or false")]

#: A count of at least one (draws, states, harmonics, jobs): the type Python arguments are checked with.
Count = Whole(1)
#: A video's frame rate [1/s].
FPS = Number(gt=0, le=1000, unit="1/s", expected="a number in (0, 1000] frames per second")


def check_text(value: Any) -> str:
    if not isinstance(value, str):
        fail(f"expected a string, got {shown(value)}")
    return value


Text = Annotated[str, BeforeValidator(check_text), Doc("string")]


def check_name(value: Any) -> str:
    if not isinstance(value, str) or not NAME_PATTERN.match(value) or ".." in value:
        fail("expected a name of letters, digits, '_', '-' or '.' (1-64 characters, not starting "
             f"with '.' or containing '..'), got {shown(value)}")
    return value


Name = Annotated[str, BeforeValidator(check_name), Doc("name", "", "letters, digits, _ - . (1-64, no leading '.')")]


def Choice(options: tuple[str, ...], *, sep: str = ": ") -> Any:
    """One of ``options`` (strings); a list or table is refused like any other wrong value."""

    def check(value: Any) -> str:
        if not isinstance(value, str) or value not in options:
            fail(f"expected one of{sep}{', '.join(options)}, got {shown(value)}")
        return value

    return Annotated[str, BeforeValidator(check), Doc("one of", "", ", ".join(options))]


def at(key: str, check: typing.Callable[[Any], Any], value: Any) -> Any:
    """``check(value)``, its error named at ``key`` below the current location (``"[2]"``, a
    table's key, ``"name[0]"``)."""
    try:
        return check(value)
    except PydanticCustomError as exc:
        fail(exc.context["message"], key=key)


def non_empty(value: Any, what: str, *, most: int, of: str = "values", **key: Any) -> Any:
    """``value`` if it is a non-empty list (or tuple) of at most ``most`` items; else the error
    ``expected <what>`` or ``expected at most <most> <of>`` (named at ``key=``, if given)."""
    if not isinstance(value, (list, tuple)) or not value:
        fail(f"expected {what}, got {shown(value)}", **key)
    if len(value) > most:
        fail(f"expected at most {most} {of}, got {len(value)}", **key)
    return value


def each(items: typing.Iterable[Any], check: typing.Callable[[Any], Any], *, where: str = "") -> tuple[Any, ...]:
    """``check`` of each of ``items``, in order; an error named at ``<where>[i]``."""
    return tuple(at(f"{where}[{i}]", check, item) for i, item in enumerate(items))


def _items(value: Any, what: str) -> list[Any]:
    if isinstance(value, (str, bytes, Mapping)) or not isinstance(value, (list, tuple, np.ndarray)):
        fail(f"expected {what}, got {shown(value)}")
    if len(value) > MAX_LIST:
        fail(f"expected {what}, got {len(value)} values")
    return list(value)


def check_vector(value: Any, info: ValidationInfo | None, *, gt=None, ge=None, le=None, length: int | None = None,
                 scalar: bool = False, expected: str | None = None) -> tuple[float, ...]:
    """A list of numbers, one per joint (the context's ``n``) or ``length`` of them; with
    ``scalar`` one number stands for every joint. Elements are checked at ``[i]``."""
    n = length if length is not None else _context(info).get("n")
    if scalar and is_number(value):
        check_number(value, gt=gt, ge=ge, le=le, expected=expected)
        return (float(value),) * n if n is not None else (float(value),)
    size = f"{n} numbers" if n is not None else "numbers"
    items = _items(value, f"a list of {size}" + (" or one number" if scalar else ""))
    if n is not None and len(items) != n:
        fail(f"expected {n} numbers{' (one per joint)' if length is None else ''}, got {len(items)}")
    if not items:
        fail("expected at least one number, got an empty list")
    return each(items, lambda item: check_number(item, gt=gt, ge=ge, le=le, expected=expected))


def Vector(*, gt=None, ge=None, le=None, unit: str = "", length: int | None = None, scalar: bool = False,
           expected: str | None = None) -> Any:
    """Numbers, one per joint (``length`` fixed instead); ``scalar``: one number for all joints."""
    kind = (f"{length} numbers" if length else "one number per joint") + (" (or one for all)" if scalar else "")
    return Annotated[tuple[float, ...], BeforeValidator(lambda v, info: check_vector(
        v, info, gt=gt, ge=ge, le=le, length=length, scalar=scalar, expected=expected)), Doc(kind, unit, _bounds(gt, ge, le))]


def Numbers(*, gt=None, ge=None, le=None, unit: str = "", finite: bool = True) -> Any:
    """A list of numbers of any length (not per joint): checked for type only beyond the bounds."""

    def check(value: Any) -> tuple[float, ...]:
        return each(_items(value, "a list of numbers"), lambda item: check_number(item, gt=gt, ge=ge, le=le, finite=finite))

    return Annotated[tuple[float, ...], BeforeValidator(check), Doc("list of numbers", unit, _bounds(gt, ge, le))]


#: Finite numbers, a list of any length (a Python argument's sequence).
FLOATS = Numbers()


def Strings(*, non_empty: bool = True, what: str = "names") -> Any:
    """A list of strings (controller names, preset keys)."""

    def check(value: Any) -> tuple[str, ...]:
        items = _items(value, f"a {'non-empty ' if non_empty else ''}list of {what}")
        if non_empty and not items:
            fail(f"expected a non-empty list of {what}, got {shown(value)}")
        for i, item in enumerate(items):
            if not isinstance(item, str):
                fail(f"expected a list of {what}, got {shown(value)}")
        return tuple(items)

    return Annotated[tuple[str, ...], BeforeValidator(check), Doc(f"list of {what}")]


def resolve_path(value: Any, info: ValidationInfo | None, *, must_exist: bool, suffix: str | None = None,
                 what: str = "a path to a file", missing: str = "file") -> Path:
    """A path string resolved against the context's ``base`` (the file's folder; else the current
    folder), absolute; a missing file is refused when ``must_exist``."""
    if not isinstance(value, (str, Path)) or not str(value) or "\x00" in str(value):
        fail(f"expected {what}, got {shown(value)}")
    path = Path(value)
    if suffix is not None and path.suffix != suffix:
        fail(f"expected a path ending in {suffix}, got {shown(value)}")
    if not path.is_absolute():
        path = Path(_context(info).get("base") or Path.cwd()) / path
    if must_exist and not path.is_file():
        fail(f"no such {missing} {str(path)!r}")
    return path.resolve() if must_exist else path


def FilePath(*, must_exist: bool = True, suffix: str | None = None, what: str = "a path to a file", missing: str = "file") -> Any:
    """A file's path, relative to the file that names it (absolute paths kept)."""
    return Annotated[Path, BeforeValidator(lambda v, info: resolve_path(v, info, must_exist=must_exist, suffix=suffix, what=what,
                                                                        missing=missing)),
                     Doc("path", "", ("an existing file" if must_exist else "") + (f", ending in {suffix}" if suffix else "")
                         + ", relative to the file")]


class Section(BaseModel):
    """A table of a file: known keys only (an unknown key is named with the known ones), frozen.

    Subclasses declare their keys as fields with the value types above; ``Field(description=...)``
    is what ``docs/files.md`` says of the key. ``OPEN = True`` lets keys beyond the fields through
    (a controller's gains, which its own Gains dataclass checks).
    """

    # extra keys are refused by _table and _keys below (naming the known ones), or kept for OPEN sections
    model_config = ConfigDict(frozen=True, extra="allow", arbitrary_types_allowed=True, defer_build=True)
    #: What a value that is not a table should be called in the error.
    TABLE: typing.ClassVar[str] = "a table"
    #: Keys beyond the fields are let through (kept in ``model_extra``).
    OPEN: typing.ClassVar[bool] = False

    @model_validator(mode="before")
    @classmethod
    def _table(cls, data: Any) -> Any:
        if isinstance(data, BaseModel):
            return data
        if not isinstance(data, Mapping):
            fail(f"expected {cls.TABLE}, got {shown(data)}")
        return cls._keys(data)

    @classmethod
    def _keys(cls, data: Mapping) -> Any:
        """The table ``data`` with its keys checked: string keys only, none beyond the fields
        unless ``OPEN``. A section that reads its keys its own way overrides this."""
        if not cls.OPEN:
            allowed = tuple(cls.model_fields)
            for key in data:
                if key not in allowed:
                    fail(f"unknown key; expected one of: {', '.join(allowed)}", key=str(key))
        for key in data:
            if not isinstance(key, str):
                fail(f"expected string keys, got {shown(key)}")
        return data

    def given(self) -> set[str]:
        """The keys the file gave (not defaults)."""
        return set(self.model_fields_set)


def _where(loc: tuple[Any, ...], root: str) -> str:
    out = root
    for item in loc:
        if isinstance(item, int):
            out += f"[{item}]"
        elif isinstance(item, str) and item.startswith("kind="):  # a discriminated union's tag
            continue
        elif isinstance(item, str) and item.startswith("["):
            out += item
        else:
            out += f".{item}" if out else str(item)
    return out


def message(error: Mapping[str, Any], root: str = "") -> str:
    """One pydantic error as ``<key path>: <what> (<expected>)``, today's one-line form."""
    loc = tuple(error.get("loc", ()))
    kind = error.get("type")
    ctx = error.get("ctx") or {}
    if kind == "jointlab":
        key = ctx.get("key")
        return f"{_where(loc + ((key,) if key is not None else ()), root)}: {ctx['message']}"
    if kind == "missing":
        return f"{_where(loc, root)}: missing; this key is required"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        got = error.get("input")
        got = got.get("kind") if isinstance(got, Mapping) else got
        tags = [t.strip().strip("'").replace("kind=", "") for t in str(ctx.get("expected_tags", "")).split(",")]
        where = _where(loc, root)
        if kind == "union_tag_not_found" and not isinstance(error.get("input"), Mapping):
            return f"{where}: expected a table, got {shown(got)}"
        return f"{where}{'.' if where else ''}kind: expected one of: {', '.join(tags)}, got {shown(got)}"
    return f"{_where(loc, root)}: {error.get('msg', kind)}, got {shown(error.get('input'))}"


def validate(model: type[BaseModel], data: Any, *, where: str = "", **context: Any) -> Any:
    """``model`` validated from ``data`` with ``context``; the first error as one ConfigError
    naming its key path under ``where`` (the one place pydantic's errors become jointlab's)."""
    try:
        return model.model_validate(data, context=context)
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
        raise ConfigError(message(errors[0], where)) from None
    except RecursionError:
        raise ConfigError(f"{where or 'file'}: nested too deeply") from None


def validate_value(annotation: Any, value: Any, *, where: str, **context: Any) -> Any:
    """One value of type ``annotation`` validated outside a model (a CLI flag, a Python argument)."""
    try:
        return _adapter(annotation).validate_python(value, context=context)
    except ValidationError as exc:
        raise ConfigError(message(exc.errors(include_url=False)[0], where)) from None


_ADAPTERS: dict[int, Any] = {}


def _adapter(annotation: Any) -> Any:
    from pydantic import TypeAdapter

    key = id(annotation)
    if key not in _ADAPTERS:
        _ADAPTERS[key] = (annotation, TypeAdapter(annotation))
    return _ADAPTERS[key][1]

"""The checks of values that reach jointlab through its Python API (gains, parameters, arguments),
each rule written once, each failure one :class:`~jointlab.errors.ConfigError` in today's one-line
form::

    <where>: expected <what was expected>, got <the value>

Files are checked by :mod:`jointlab.schema`; these are the same rules for values that come from
Python: what "a number" is (a real number of Python or NumPy, not a bool: :func:`is_number`, which
the schema's value types use too), finiteness, bounds, whole numbers, flags, choices, types,
per-joint vectors and arrays of a given shape. ``expected=`` replaces the generic text of a check
where a field has its own words (``"a control period > 0 s"``); :func:`under` prefixes the errors of
a block with the key path they occur under. Only NumPy is imported here (no pydantic), so the
parameter classes can check their fields without slowing ``jointlab --help``.
"""

from __future__ import annotations

import contextlib
import math
import typing
from typing import Any, Iterator

import numpy as np

from jointlab.errors import ConfigError

__all__ = ["is_number", "is_whole", "shown", "refuse", "under", "known_keys", "judge_number", "number",
           "judge_whole", "whole", "FLAG_TYPES", "flag", "choice", "instance", "vector", "per_joint", "array"]


def is_number(value: Any) -> bool:
    """A real number of Python or NumPy, not a bool (the one definition; the schema's too)."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def is_whole(value: Any) -> bool:
    """A whole number of Python or NumPy (not a bool, not a float such as 2.0)."""
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def shown(value: Any) -> str:
    """``value`` as messages show it (its repr; NumPy scalars as plain numbers)."""
    if isinstance(value, np.generic):
        value = value.item()
    return repr(value)


def refuse(where: str, expected: str, got: Any, *, show: bool = True) -> typing.NoReturn:
    """Raise ``<where>: expected <expected>, got <got>`` (``got`` shown as its repr unless ``show``
    is false, for a value already written out: a shape, a type name)."""
    raise ConfigError(f"{where}: expected {expected}, got {shown(got) if show else got}")


@contextlib.contextmanager
def under(where: str, *, sep: str = ": ", once: bool = False) -> Iterator[None]:
    """ConfigErrors raised inside the block name ``where`` first: ``<where><sep><message>``
    (``sep="."`` for a key below ``where``); with ``once``, a message that already starts with
    ``where`` is kept as it is."""
    try:
        yield
    except ConfigError as exc:
        message = str(exc)
        raise ConfigError(message if once and message.startswith(where) else f"{where}{sep}{message}") from None


def known_keys(where: str, keys: typing.Iterable[Any], names: typing.Sequence[str], *, what: str = "key",
               sep: str = ": ", none: str = "none") -> None:
    """Refuse the first of ``keys`` not in ``names``: ``<where>.<key>: unknown <what>; expected one
    of<sep><names>`` (``none`` when there are no names)."""
    for key in keys:
        if key not in names:
            raise ConfigError(f"{where}.{key}: unknown {what}; expected one of{sep}{', '.join(names) if names else none}")


def judge_number(value: Any, *, gt: float | None = None, ge: float | None = None, le: float | None = None,
                 lt: float | None = None, unit: str = "", finite: bool = True, expected: str | None = None,
                 plural: bool = False) -> tuple[float, str | None]:
    """The rule of a number, once, for :func:`number` and the schema's number types: ``(value as a
    float, None)``, or ``(nan, what was expected)`` when ``value`` is not a real number (a bool is
    not), not finite (unless ``finite=False``), or outside the first bound it breaks (``a value >
    gt``, ``>= ge``, ``<= le``, ``< lt``; ``plural``: ``numbers``, ``finite numbers``, ``values >
    gt``, for an element of a list). ``expected`` replaces every one of these texts."""
    if not is_number(value):
        return math.nan, expected or ("numbers" if plural else "a number")
    try:
        out = float(value)
    except OverflowError:  # an int beyond a double
        return math.nan, expected or ("finite numbers" if plural else "a finite number")
    if finite and not math.isfinite(out):
        return math.nan, expected or ("finite numbers" if plural else "a finite number")
    for sign, bound, breaks in ((">", gt, lambda b: out <= b), (">=", ge, lambda b: out < b),
                                ("<=", le, lambda b: out > b), ("<", lt, lambda b: out >= b)):
        if bound is not None and breaks(bound):  # NaN breaks none (it is refused as not finite)
            return math.nan, expected or f"{'values' if plural else 'a value'} {sign} {bound:g}{' ' + unit if unit else ''}"
    return out, None


def number(where: str, value: Any, *, gt: float | None = None, ge: float | None = None, le: float | None = None,
           lt: float | None = None, unit: str = "", finite: bool = True, expected: str | None = None,
           plural: bool = False) -> float:
    """``value`` as a float by :func:`judge_number`'s rule; else ``<where>: expected ..., got <value>``."""
    out, problem = judge_number(value, gt=gt, ge=ge, le=le, lt=lt, unit=unit, finite=finite, expected=expected,
                                plural=plural)
    if problem is not None:
        refuse(where, problem, value)
    return out


def judge_whole(value: Any, *, lo: int = 0, hi: int | None = None, expected: str | None = None) -> str | None:
    """The rule of a whole number, once (here and the schema's): None when ``value`` is a whole
    number of Python or NumPy (not a bool, not 2.0) from ``lo`` to ``hi``, else what was expected."""
    if not is_whole(value) or value < lo or (hi is not None and value > hi):
        return expected or (f"a whole number >= {lo}" if hi is None else f"a whole number from {lo} to {hi}")
    return None


def whole(where: str, value: Any, *, lo: int = 0, hi: int | None = None, expected: str | None = None) -> int:
    """``value`` as an int by :func:`judge_whole`'s rule; else ``<where>: expected ..., got <value>``."""
    problem = judge_whole(value, lo=lo, hi=hi, expected=expected)
    if problem is not None:
        refuse(where, problem, value)
    return int(value)


#: What a flag is: a bool of Python or NumPy (1, 0 and "true" are not).
FLAG_TYPES = (bool, np.bool_)


def flag(where: str, value: Any) -> bool:
    """``value``, a bool (Python's or NumPy's)."""
    if not isinstance(value, FLAG_TYPES):
        refuse(where, "true or false", value)
    return bool(value)


def choice(where: str, value: Any, options: typing.Sequence[str], *, sep: str = " ", expected: str | None = None) -> str:
    """``value``, one of the strings ``options`` (``expected one of<sep>a, b, c``, or ``expected``)."""
    if not isinstance(value, str) or value not in options:
        refuse(where, expected or f"one of{sep}{', '.join(options)}", value)
    return value


def instance(where: str, value: Any, kind: type | tuple[type, ...], what: str | None = None) -> Any:
    """``value`` if it is an instance of ``kind``; else ``expected <what>, got <its type's name>``."""
    if not isinstance(value, kind):
        kinds = kind if isinstance(kind, tuple) else (kind,)
        what = what or " or ".join(("an " if k.__name__[0] in "AEIOUaeiou" else "a ") + k.__name__ for k in kinds)
        refuse(where, what, type(value).__name__, show=False)
    return value


def vector(where: str, value: Any, n: int | None = None, *, gt: float | None = None, ge: float | None = None,
           le: float | None = None, unit: str = "", expected: str | None = None, empty: str = "at least one joint"
           ) -> tuple[float, ...]:
    """A sequence of numbers, one per joint (``n`` of them when given), each checked by
    :func:`number` at ``where[i]``; a string, a mapping or a scalar is not a sequence."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        refuse(where, expected or "a sequence of numbers (one per joint)", value)
    out = tuple(number(f"{where}[{i}]", v, gt=gt, ge=ge, le=le, unit=unit) for i, v in enumerate(value))
    if not out:
        refuse(where, empty, "an empty sequence", show=False)
    if n is not None and len(out) != n:
        refuse(where, f"{n} values (one per joint)", f"{len(out)}: {out}", show=False)
    return out


def per_joint(where: str, value: Any, n: int, *, gt: float | None = None, ge: float | None = None,
              le: float | None = None, unit: str = "") -> np.ndarray:
    """A value given as one number for every joint or one per joint, as an (n,) float array; each
    element checked by :func:`number` (plural messages: ``expected values > 0``) at ``where``."""
    arr = np.atleast_1d(np.asarray(value, dtype=object))
    if arr.ndim != 1 or arr.size not in (1, n):
        refuse(where, f"a number or {n} numbers (one per joint)", value)
    out = np.array([number(where, item, gt=gt, ge=ge, le=le, unit=unit, plural=True) for item in arr], dtype=float)
    return np.broadcast_to(out, (n,)).copy() if out.size == 1 else out


def array(where: str, value: Any, *, shape: tuple[int, ...] | None = None, finite: bool = True, dtype: Any = float,
          what: str = "a real array", shape_note: str = "") -> np.ndarray:
    """``value`` as a new NumPy array of ``dtype``: convertible (``expected <what>``), of ``shape``
    (``expected shape (2, 4)<shape_note>, got (3, 4)``) and, unless ``finite=False``, finite
    (``expected finite values``)."""
    if isinstance(value, (str, bytes)):
        refuse(where, what, value)
    try:
        out = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError, OverflowError):
        refuse(where, what, value)
    if shape is not None and out.shape != tuple(shape):
        refuse(where, f"shape {tuple(shape)}{shape_note}", out.shape, show=False)
    if finite and not np.all(np.isfinite(out)):
        refuse(where, "finite values", out.tolist() if out.size <= 64 else f"{np.count_nonzero(~np.isfinite(out))} "
               "non-finite values", show=out.size <= 64)
    return out

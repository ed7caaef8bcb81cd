"""``docs/files.md``, generated from the schema: every key of every file kind, with its type,
unit, default and bounds. Run ``python -m jointlab.schema.docs > docs/files.md`` after changing a
section or a kind; ``tests/test_schema.py`` checks that the committed page is current."""

from __future__ import annotations

import inspect
import sys
import typing
from typing import Any, Iterator

from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from jointlab.schema.core import Doc, Section
from jointlab.schema.kinds import BENCH, KINDS
from jointlab.schema import sections

HEADER = """# File reference

Generated from the schema (`jointlab.schema`) by `python -m jointlab.schema.docs > docs/files.md`;
`tests/test_schema.py` fails when this page and the schema differ. Every file is TOML; nothing in a
file is evaluated as code. Units are SI. A key path names a key inside its table (`plant.seed`);
`[[controllers]]` and `[[plants]]` are arrays of tables. "per joint" lists have one number per
joint of the arm (the `[arm]`'s link count or the `[robot]`'s joints); "(or one for all)" takes one
number for every joint. Paths are relative to the file that names them. A bad value is refused
with one line, `<key path>: <what> (<expected>), got <value>`, before any output exists.

Bounds that are physical choices, with their reasons:

- initial positions: |q| <= {max_q:g} rad (a joint angle beyond a few turns only winds the same pose,
  and the stiffest shipped position gain times it stays far below MuJoCo's 1e10 N·m command bound);
- initial velocities: |q̇| <= {max_dq:g} rad/s (above any motor's no-load speed after its gear);
- `plant.position_noise` <= {max_noise:g} rad (a sensor whose noise is a radian does not measure a joint);
- a run has at most {max_rows} rows (`duration / plant.control_period`): its arrays stay within
  memory whatever the period; the duration must be a whole number of control periods, at least one
  (it is refused otherwise, never rounded);
- a sinusoid's `omega` is at most π/control_period (the loop's Nyquist frequency) and a circle's
  `period` at least two control periods, checked once the reference is known to be finite over the
  run (before any output);
{plant_bounds}
"""


def _unwrap(annotation: Any) -> Iterator[Any]:
    """Every type inside ``annotation`` (through Annotated, Optional, Union, tuple, list)."""
    yield annotation
    for arg in typing.get_args(annotation):
        if arg is not Ellipsis and not isinstance(arg, (str, int, float)) and arg is not type(None):
            yield from _unwrap(arg)


def _doc(field: FieldInfo) -> Doc | None:
    for meta in field.metadata:
        if isinstance(meta, Doc):
            return meta
    for tp in _unwrap(field.annotation):
        for meta in getattr(tp, "__metadata__", ()):
            if isinstance(meta, Doc):
                return meta
    return None


def _sections(field: FieldInfo) -> list[type[Section]]:
    found = []
    for tp in _unwrap(field.annotation):
        if isinstance(tp, type) and issubclass(tp, Section) and tp not in found:
            found.append(tp)
    return found


def _is_array(field: FieldInfo) -> bool:
    return any(typing.get_origin(tp) in (tuple, list) for tp in _unwrap(field.annotation))


def _default(field: FieldInfo) -> str:
    if field.default_factory is not None:  # a section of defaults
        return "—"
    if field.default is PydanticUndefined:
        return "required"
    value = field.default
    if value is None or isinstance(value, Section) or value == {}:
        return "—"
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def rows(model: type[Section], prefix: str = "") -> Iterator[tuple[str, ...]]:
    """(key path, type, unit, default, bounds, description) for every key of ``model``, its
    sections' keys after it."""
    nested = []
    for name, field in model.model_fields.items():
        path = f"{prefix}{name}"
        subs = [s for s in _sections(field) if s is not sections.PlantEntry or model is not sections.PlantEntry]
        doc = _doc(field)
        if subs and doc is None:
            kind = "array of tables" if _is_array(field) else "table"
        else:
            kind = doc.type if doc else "value"
        unit = doc.unit if doc else ""
        bounds = doc.bounds if doc else ""
        if model is sections.Arm and name in _arm_limits():  # the arm's own bounds (ArmParams)
            lo, hi, unit = _arm_limits()[name]
            bounds = f"{lo:g} to {hi:g}"
        elif model is sections.Arm and name == "com_offsets":
            unit, bounds = "m", "0 to the link's length"
        yield (f"`{path}`", kind, unit, _default(field), bounds, field.description or "")
        for sub in subs:
            nested.append((f"{path}[]" if _is_array(field) and doc is None else path, sub))
    if getattr(model, "OPEN_ROW", None):  # keys of a pattern the section documents itself
        key, kind, what = model.OPEN_ROW
        yield (f"`{prefix}{key}`", kind, "", "", "", what)
    elif model.OPEN:
        what = ("the controller's gains, checked by its own Gains dataclass (docs/controllers.md)"
                if model is sections.Controller else inspect.cleandoc(model.__doc__ or "").replace("\n", " "))
        yield (f"`{prefix}<name>`", "value" if model is sections.Controller else "list of 3 paths", "", "", "", what)
    for path, sub in nested:
        if sub.__name__ in sections.REFERENCES_BY_CLASS:
            kind = sections.REFERENCES_BY_CLASS[sub.__name__]
            yield (f"`{path}` (kind = \"{kind}\")", "table", "", "", "", sub.__doc__.strip().splitlines()[0])
        yield from rows(sub, f"{path}.")


def _arm_limits() -> dict[str, tuple[float, float, str]]:
    from jointlab.arm.params import LIMITS

    return LIMITS


def _table(model: type[Section]) -> list[str]:
    lines = ["| key | type | unit | default | bounds | description |", "|---|---|---|---|---|---|"]
    seen = set()
    for row in rows(model):
        if row[0] in seen:
            continue
        seen.add(row[0])
        lines.append("| " + " | ".join(_cell(c) for c in row) + " |")
    return lines


def text() -> str:
    """The whole of ``docs/files.md``."""
    plant_bounds = "\n".join(f"- `plant.{key}` <= {bound:g} {unit}".rstrip() + f" ({why})"
                             for key, (bound, unit, why) in sections.PLANT_BOUNDS.items())
    out = [HEADER.format(max_q=sections.MAX_POSITION, max_dq=sections.MAX_VELOCITY, max_noise=sections.MAX_POSITION_NOISE,
                         max_rows=sections.MAX_ROWS, plant_bounds=plant_bounds)]
    out.append("Kinds: " + ", ".join(f"[{name}](#{name})" for name in KINDS) + ", [bench](#bench).\n")
    for name, (model, reader, shipped) in KINDS.items():
        out += [f"## {name}", "", inspect.cleandoc(model.__doc__ or ""), "", f"Read by: {reader}. Shipped: {shipped}.", ""]
        out += _table(model)
        out.append("")
    out += ["## bench", "", "The benchmark files of `experiments/bench/` (`jointlab bench`) are files of the kinds above, "
            "read by the same schema:", ""]
    out += [f"- `experiments/bench/{pattern}`: {kind} files" for pattern, kind in BENCH.items()]
    out.append("")
    return "\n".join(out)


def main() -> int:
    sys.stdout.write(text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Boundaries files in, experiment files out: :func:`load_rows` reads a boundaries file
(:class:`jointlab.schema.boundaries.BoundariesFile`) into :class:`~jointlab.analysis.study.RowSpec`
rows; :func:`toml_text` writes a trial's experiment document as a file ``jointlab run`` reads."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from jointlab.errors import ConfigError
from jointlab.analysis.study import RowSpec


@dataclass(frozen=True)
class Study:
    """A validated boundaries file: its name, description, source and rows."""

    name: str
    description: str
    source: Path
    rows: tuple[RowSpec, ...]


def _label(entry: dict) -> str:
    return str(entry.get("name") or entry.get("type"))


def _absolute(doc: dict, base: Path) -> dict:
    """The document with its file paths ([robot]'s mjcf, urdf; controller_model) absolute, so a
    copy written elsewhere names the same files."""
    def resolve(value: Any) -> Any:
        return str((base / value).resolve()) if isinstance(value, str) and not Path(value).is_absolute() else value

    if isinstance(doc.get("robot"), dict):
        doc["robot"] = {k: resolve(v) if k in ("mjcf", "urdf") else v for k, v in doc["robot"].items()}
    if "controller_model" in doc:
        doc["controller_model"] = resolve(doc["controller_model"])
    return doc


def row_spec(i: int, row: Any, study: Any, base_folder: Path) -> RowSpec:
    """Row ``i`` of a validated file as a :class:`RowSpec`: its base experiment read, reduced to the
    row's controller (its gains over), the row's [plant] keys over the base's, q_d as a constant
    reference. ConfigError naming ``rows[i]`` for what the base file cannot give."""
    from jointlab.io.validate import read_toml

    where = f"rows[{i}]"
    data, _ = read_toml(Path(row.experiment), "experiment")
    doc = copy.deepcopy(data)
    entries = doc.get("controllers") if isinstance(doc.get("controllers"), list) else []
    chosen = [e for e in entries if isinstance(e, dict) and _label(e) == row.controller]
    if not chosen:
        known = ", ".join(_label(e) for e in entries if isinstance(e, dict))
        raise ConfigError(f"{where}.controller: no controller {row.controller!r} in {Path(row.experiment).name} "
                          f"(expected one of: {known})")
    entry = dict(chosen[0])
    entry.update(row.gains or {})
    doc["controllers"] = [entry]
    doc.pop("comparisons", None)
    reference = doc.get("reference") if isinstance(doc.get("reference"), dict) else {}
    if row.q_d is not None:
        doc["reference"] = {"kind": "constant", "q": [float(v) for v in row.q_d]}
    elif reference.get("kind") != "constant":
        raise ConfigError(f"{where}.q_d: {Path(row.experiment).name}'s reference is {reference.get('kind')!r}; a row "
                          "regulates to a constant pose (expected q_d, or a base file with a constant reference)")
    if row.plant is not None:
        base_plant = doc.get("plant", {})
        plant = {"preset": base_plant} if isinstance(base_plant, str) else dict(base_plant)
        for key in row.plant.given():
            value = getattr(row.plant, key)
            plant[key] = list(value) if isinstance(value, tuple) else (value.model_dump() if hasattr(value, "model_dump") else value)
        doc["plant"] = plant
    doc = _absolute(doc, Path(row.experiment).parent)
    source = Path(row.experiment)
    n = len(doc["reference"]["q"])
    arm = row.arm or (Path(doc["robot"]["mjcf"]).stem if isinstance(doc.get("robot"), dict) else f"{n}R")
    name = f"{i:02d}_{row.controller}_{arm}_{row.feature}"
    spec = RowSpec(name=name, document=doc, source=str(source), controller=row.controller, arm=arm, feature=row.feature,
                   lo=float(row.lo), hi=float(row.hi), duration=float(row.duration or study.duration),
                   perturbation=float(study.perturbation), rel_tol=float(study.rel_tol))
    try:  # the base experiment as the row makes it: every check of a file ``jointlab run`` reads
        from jointlab.experiments.files import parse_experiment

        parse_experiment(doc, source=source)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {source.name}: {exc}") from None
    return spec


def load_rows(path: str | Path) -> Study:
    """Read and validate a boundaries file; each row's base experiment is read and checked too."""
    from jointlab.io.validate import read_toml
    from jointlab.schema.boundaries import BoundariesFile
    from jointlab.schema.core import validate

    path = Path(path)
    data, _ = read_toml(path, "boundaries")
    try:
        doc = validate(BoundariesFile, data, base=path.parent)
        rows = tuple(row_spec(i, row, doc, path.parent) for i, row in enumerate(doc.rows))
    except ConfigError as exc:
        raise ConfigError(f"{path.name}: {exc}") from None
    return Study(doc.name, doc.description, path, rows)


# ---- TOML out -------------------------------------------------------------------------------------
def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ConfigError(f"toml: cannot write {v!r}")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    if hasattr(v, "item"):  # a NumPy scalar
        return _value(v.item())
    raise ConfigError(f"toml: cannot write a {type(v).__name__}")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else _value(k)


def toml_text(doc: dict, *, header: str = "") -> str:
    """A TOML document of plain values, tables and arrays of tables (every float written exactly)."""
    lines = [f"# {line}" for line in header.splitlines()]
    tables, arrays = [], []
    for k, v in doc.items():
        if isinstance(v, dict):
            tables.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in tables:
        lines += ["", f"[{_key(k)}]"] + [f"{_key(a)} = {_value(b)}" for a, b in v.items()]
    for k, v in arrays:
        for item in v:
            lines += ["", f"[[{_key(k)}]]"] + [f"{_key(a)} = {_value(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"

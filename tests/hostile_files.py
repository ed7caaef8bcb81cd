"""Files made to break jointlab's readers, shared by the hostile tests (tests/test_hostile_input.py,
tests/test_hostile_pool.py) and the schema's (tests/test_schema.py).

A hostile file starts from a small valid document: :func:`hostile_file` rescales its numbers (a
plausible file), or sets one to three of its keys to hostile values or removes them
(:func:`mutate`), then may cut the text short, flip bytes or replace it by random bytes
(:func:`corrupt`). Every choice is drawn from the ``random.Random`` the caller passes, in a fixed
order, so a seed gives the same bytes on every run. :func:`toml_text` writes a document as TOML.
"""

from __future__ import annotations

import copy
import json
import math
import random
from collections.abc import Callable, Sequence
from typing import Any

#: The smallest valid experiment file: 20 ms of a constant reference under one pd controller.
MINI_PD = """name = "mini"
duration = 0.02
[reference]
kind = "constant"
q = [0.1, 0.1]
[[controllers]]
type = "pd"
kp = 500.0
kd = 100.0
"""
#: :data:`MINI_PD` with a pole-placement controller beside the pd.
MINI_PD_PP = MINI_PD + """[[controllers]]
type = "pp"
poles = [-13.0, -15.0, -11.0, -18.0]
"""

KeyPath = tuple[Any, ...]


def toml_value(v: Any) -> str:
    """One TOML value (inline tables for dicts; NaN and infinities as TOML spells them)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if v != v else "inf" if v == math.inf else "-inf" if v == -math.inf else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(x)}" for k, x in v.items()) + "}"


def is_tables(v: Any) -> bool:
    """Whether ``v`` is written as an array of tables (a non-empty list of dicts only)."""
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def toml_text(doc: dict) -> str:
    """``doc`` as TOML: scalars and arrays first, then tables, then arrays of tables."""
    lines = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict) and not is_tables(v)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += [f"[{json.dumps(k)}]"] + [f"{json.dumps(a)} = {toml_value(b)}" for a, b in v.items()]
        elif is_tables(v):
            for item in v:
                lines += [f"[[{json.dumps(k)}]]"] + [f"{json.dumps(a)} = {toml_value(b)}" for a, b in item.items()]
    return "\n".join(lines) + "\n"


def key_paths(doc: Any, prefix: KeyPath = ()):
    """Every key path of ``doc``, depth first (into tables and arrays of tables)."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield prefix + (k,)
            yield from key_paths(v, prefix + (k,))
    elif is_tables(doc):
        for i, v in enumerate(doc):
            yield from key_paths(v, prefix + (i,))


def change(doc: dict, path: KeyPath, value: Any) -> bool:
    """Set the key at ``path`` of ``doc`` to ``value`` (None: remove the key); False, and ``doc``
    unchanged, where the path no longer leads to a table (an earlier change replaced one)."""
    target = doc
    try:
        for key in path[:-1]:
            target = target[key]
        if value is None:
            del target[path[-1]]
        else:
            target[path[-1]] = value
    except (TypeError, KeyError, IndexError):
        return False
    return True


def mutate(doc: dict, rng: random.Random, paths: Sequence[KeyPath] | Callable[[dict], Sequence[KeyPath]],
           values: Sequence[Any], *, chosen: Callable[[Any], None] | None = None) -> None:
    """Change one to three keys of ``doc`` in place: each at a path drawn from ``paths`` (a list,
    or a function of the document as the earlier changes left it), set to a copy of a value drawn
    from ``values`` (None removes the key). ``chosen`` is told each value drawn, before it is set."""
    for _ in range(rng.randint(1, 3)):
        path = rng.choice(paths(doc) if callable(paths) else paths)
        value = copy.deepcopy(rng.choice(values))
        if chosen is not None:
            chosen(value)
        change(doc, path, value)


def rescaled(v: Any, factor: Callable[[], float]) -> Any:
    """``v`` with every float multiplied by its own draw of ``factor()`` (depth first)."""
    if isinstance(v, float):
        return v * factor()
    if isinstance(v, list):
        return [rescaled(x, factor) for x in v]
    return {k: rescaled(x, factor) for k, x in v.items()} if isinstance(v, dict) else v


def corrupt(text: bytes, rng: random.Random, *, cut: float, flip: float, flips: int, garbage: float = 0.0) -> bytes:
    """``text`` cut short at a random length (probability ``cut``), with 1 to ``flips`` random bytes
    overwritten (up to ``flip``), replaced by 1 to 400 random bytes (up to ``garbage``), else as is."""
    mode = rng.random()
    if mode < cut:
        return text[: rng.randint(0, len(text))]
    if mode < flip:
        data = bytearray(text)
        for _ in range(rng.randint(1, flips)):
            data[rng.randrange(len(data))] = rng.randrange(256)
        return bytes(data)
    if mode < garbage:
        return bytes(rng.randrange(256) for _ in range(rng.randint(1, 400)))
    return text


def hostile_file(rng: random.Random, base: dict, *, plausible: float, factor: Callable[[], float],
                 paths: Sequence[KeyPath] | Callable[[dict], Sequence[KeyPath]], values: Sequence[Any],
                 cut: float, flip: float, flips: int, garbage: float = 0.0, rescale: Sequence[str] | None = None,
                 chosen: Callable[[Any], None] | None = None) -> bytes:
    """One hostile file drawn with ``rng`` from the valid document ``base`` (left unchanged).

    With probability ``plausible`` a plausible file: every float of ``base`` (of its top-level keys
    ``rescale`` only, when given) times its own ``factor()``, nothing else changed. Otherwise
    :func:`mutate` with ``paths``, ``values`` and ``chosen``, written as TOML and passed through
    :func:`corrupt` with ``cut``, ``flip``, ``flips`` and ``garbage``.
    """
    doc = copy.deepcopy(base)
    if rng.random() < plausible:
        doc = {k: rescaled(v, factor) if rescale is None or k in rescale else v for k, v in doc.items()}
        return toml_text(doc).encode()
    mutate(doc, rng, paths, values, chosen=chosen)
    return corrupt(toml_text(doc).encode("utf-8", "surrogatepass"), rng, cut=cut, flip=flip, flips=flips, garbage=garbage)

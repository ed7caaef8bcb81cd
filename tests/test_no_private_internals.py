"""src/ uses the public APIs of MuJoCo and Numba only (issue 23): no private symbol, no private
attribute, no library loaded by hand. Any MuJoCo or Numba release may change or remove these."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: What may not appear in src/, each with why.
FORBIDDEN = {
    r"_mjPRIVATE": "MuJoCo's private C symbols (e.g. its XML writer's precision)",
    r"\._address\b": "a private attribute (MjModel._address: the struct's memory address)",
    r"CompileResultWAP": "Numba's private compile-result wrapper",
    r"\.entry_point\b": "Numba's private entry point of a compiled overload",
    r"overloads\[": "Numba's private table of a dispatcher's compiled overloads",
    r"\bCDLL\b|ctypes\.cdll|libmujoco": "a shared library (libmujoco) loaded by hand beside the mujoco package",
    r"_setconst": "MuJoCo's private mj_setConst",
}
_PATTERN = re.compile("|".join(f"(?:{p})" for p in FORBIDDEN))


def offences(text: str) -> list[str]:
    """Each ``line N: text`` of ``text`` that holds a forbidden name."""
    return [f"line {i}: {line.strip()}" for i, line in enumerate(text.splitlines(), 1) if _PATTERN.search(line)]


def test_src_uses_no_private_internals() -> None:
    files = sorted(SRC.rglob("*.py"))
    assert len(files) > 50  # the package, not an empty folder
    found = {str(path.relative_to(SRC)): hits for path in files if (hits := offences(path.read_text(encoding="utf-8")))}
    assert not found, found


@pytest.mark.parametrize("line", [
    "lib._mjPRIVATE__set_xml_precision(0)",
    "addr = model._address",
    "from numba.core.dispatcher import CompileResultWAP",
    "fn = dispatcher.overloads[sig].entry_point",
    "lib = ctypes.CDLL(str(path))",
    'for path in Path(mujoco.__file__).parent.glob("libmujoco*"):',
    "mujoco._functions._setconst(m, d)",
])
def test_each_forbidden_use_is_caught(line: str) -> None:
    assert offences(f"x = 1\n{line}\n") == [f"line 2: {line}"]


@pytest.mark.parametrize("line", [
    "importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)",  # the public plugin registry
    "def _from_entry_point(name, where):",
    "link_adr, rotor_adr = realism.joint_addresses(model, options)",
    "mujoco.mj_setConst(m, d)",
])
def test_public_names_that_look_alike_pass(line: str) -> None:
    assert offences(line) == []

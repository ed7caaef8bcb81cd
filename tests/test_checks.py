"""jointlab.checks: each rule once, each failure one line naming the field, the value and what was expected."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from jointlab import checks
from jointlab.errors import ConfigError


@pytest.mark.parametrize("value", [1, 2.5, np.float32(0.5), np.int64(3), np.float64(-1.0)])
def test_numbers_of_python_and_numpy_are_numbers(value):
    assert checks.is_number(value)
    assert checks.number("x", value) == float(value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True), "1", None, [1.0], 1j])
def test_bools_strings_lists_are_not_numbers(value):
    assert not checks.is_number(value)
    with pytest.raises(ConfigError, match=r"^x: expected a number, got "):
        checks.number("x", value)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 10**400])
def test_non_finite_numbers_are_refused(value):
    with pytest.raises(ConfigError, match=r"^gain\.kp: expected a finite number, got "):
        checks.number("gain.kp", value)
    if value != 10**400:
        assert math.isnan(checks.number("x", value, finite=False)) or math.isinf(checks.number("x", value, finite=False))


@pytest.mark.parametrize("kwargs, value, text", [
    (dict(gt=0), 0.0, "a value > 0"),
    (dict(ge=0), -1e-9, "a value >= 0"),
    (dict(le=1), 1.5, "a value <= 1"),
    (dict(lt=1), 1.0, "a value < 1"),
    (dict(gt=0, le=1000, unit="1/s"), 2000.0, "a value <= 1000 1/s"),
    (dict(gt=0, le=1000, unit="1/s"), -1.0, "a value > 0 1/s"),
])
def test_bounds_name_themselves(kwargs, value, text):
    with pytest.raises(ConfigError) as info:
        checks.number("fps", value, **kwargs)
    assert str(info.value) == f"fps: expected {text}, got {value!r}"


def test_bounds_that_hold_pass_and_expected_replaces_the_text():
    assert checks.number("x", 0.0, ge=0, le=0) == 0.0
    with pytest.raises(ConfigError) as info:
        checks.number("dt", -1.0, gt=0, expected="a control period > 0 s")
    assert str(info.value) == "dt: expected a control period > 0 s, got -1.0"


@pytest.mark.parametrize("value", [2.0, True, -1, "3", np.float64(1.0)])
def test_whole_numbers(value):
    with pytest.raises(ConfigError, match=r"^n: expected a whole number >= 0, got "):
        checks.whole("n", value)
    assert checks.whole("n", np.int32(7), lo=1, hi=7) == 7


def test_flags_choices_and_instances():
    assert checks.flag("f", np.bool_(True)) is True
    for bad in (1, 0, "true", None):
        with pytest.raises(ConfigError, match=r"^f: expected true or false, got "):
            checks.flag("f", bad)
    assert checks.choice("design", "discrete", ("continuous", "discrete")) == "discrete"
    with pytest.raises(ConfigError) as info:
        checks.choice("pp.design", ["x"], ("continuous", "discrete"))
    assert str(info.value) == "pp.design: expected one of continuous, discrete, got ['x']"
    with pytest.raises(ConfigError) as info:
        checks.instance("params", "arm", (int, float))
    assert str(info.value) == "params: expected an int or a float, got str"


def test_vectors_and_per_joint_values():
    assert checks.vector("q", np.array([1, 2.5])) == (1.0, 2.5)
    with pytest.raises(ConfigError, match=r"^q\[1\]: expected a number, got True$"):
        checks.vector("q", [0.0, True])
    with pytest.raises(ConfigError, match=r"^q: expected 2 values \(one per joint\), got 3"):
        checks.vector("q", [0.0, 1.0, 2.0], 2)
    with pytest.raises(ConfigError, match=r"^q: expected a sequence of numbers"):
        checks.vector("q", "12")
    assert_array_equal(checks.per_joint("kp", 5, 3), [5.0, 5.0, 5.0])
    assert_array_equal(checks.per_joint("kp", [1, 2], 2, gt=0), [1.0, 2.0])
    with pytest.raises(ConfigError, match=r"^kp: expected values > 0, got -1\.0$"):
        checks.per_joint("kp", [1.0, -1.0], 2, gt=0)
    with pytest.raises(ConfigError, match=r"^kp: expected a number or 2 numbers \(one per joint\)"):
        checks.per_joint("kp", [1.0, 2.0, 3.0], 2)


def test_arrays():
    out = checks.array("K", [[1, 2]], shape=(1, 2))
    assert out.dtype == float and out.shape == (1, 2)
    with pytest.raises(ConfigError, match=r"^K: expected shape \(2, 4\) for n = 2 joints, got \(1, 2\)$"):
        checks.array("K", [[1, 2]], shape=(2, 4), shape_note=" for n = 2 joints")
    with pytest.raises(ConfigError, match=r"^K: expected finite values, got \[1\.0, nan\]$"):
        checks.array("K", [1.0, math.nan])
    with pytest.raises(ConfigError, match=r"^K: expected a real array, got 'ab'$"):
        checks.array("K", "ab")
    with pytest.raises(ConfigError, match=r"^K: expected a real array, got \[\[1\], \[1, 2\]\]$"):
        checks.array("K", [[1], [1, 2]])


def test_under_prefixes_the_errors_of_a_block():
    with pytest.raises(ConfigError) as info, checks.under("controllers[0]"):
        checks.number("kp", "x")
    assert str(info.value) == "controllers[0]: kp: expected a number, got 'x'"
    with pytest.raises(ConfigError) as info, checks.under("arm", sep="."):
        checks.number("masses[0]", -1.0, gt=0)
    assert str(info.value) == "arm.masses[0]: expected a value > 0, got -1.0"
    with pytest.raises(ConfigError) as info, checks.under("pp", once=True):
        checks.number("pp.kp", None)
    assert str(info.value) == "pp.kp: expected a number, got None"
    with pytest.raises(KeyError), checks.under("x"):  # other errors pass through as they are
        raise KeyError("k")


def test_messages_stay_one_line():
    with pytest.raises(ConfigError) as info:
        checks.number("name", "a\nb\x1b[31m")
    assert "\n" not in str(info.value) and "\x1b" not in str(info.value)


def test_importing_the_checks_imports_no_pydantic():
    code = "import sys, jointlab.checks; print('pydantic' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"


def test_known_keys_name_the_first_unknown_one_and_the_known_ones():
    checks.known_keys("pp", ["poles"], ("poles", "design"))
    with pytest.raises(ConfigError) as info:
        checks.known_keys("controllers[0]", ["poles", "pols"], ("poles", "design"), what="gain")
    assert str(info.value) == "controllers[0].pols: unknown gain; expected one of: poles, design"
    with pytest.raises(ConfigError) as info:
        checks.known_keys("zero", ["kp"], (), what="gain", none="no gains")
    assert str(info.value) == "zero.kp: unknown gain; expected one of: no gains"


def test_a_controller_refuses_a_bool_as_its_control_period(model):
    from jointlab.control import make_controller

    for bad in (True, 0.0, -1e-3, math.nan, "1ms"):
        with pytest.raises(ConfigError, match=r"dt: expected a control period > 0 s, got "):
            make_controller("pd", None, model, dt=bad)
    assert make_controller("pd", None, model, dt=np.float64(1e-3)).dt == 1e-3

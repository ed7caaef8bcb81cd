"""Designs without python-control: jointlab's ctrb, acker, place, lqr, dlqr and the ZOH
discretization are python-control's results exactly (bit for bit: the same arithmetic), and the
pole-placement and LQR controllers are built without importing python-control (it costs seconds)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from jointlab.arm.params import ArmParams
from jointlab.control.design import acker, ctrb, dlqr, linear_model, lqr, lqr_gains, place, place_poles

control = pytest.importorskip("control")

DT = 1e-3
POLES = [np.array([-1300.0, -1500.0, -1100.0, -1800.0]), np.array([-40.0 + 30j, -40.0 - 30j, -90.0, -120.0])]


@pytest.fixture(scope="module")
def lin():
    return linear_model(ArmParams())


def _random_pair(seed: int, ns: int, m: int):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(ns, ns)), rng.normal(size=(ns, m))


@pytest.mark.parametrize("seed", range(4))
def test_ctrb_is_python_controls(seed):
    a, b = _random_pair(seed, 5, 2)
    np.testing.assert_array_equal(ctrb(a, b), control.ctrb(a, b))


@pytest.mark.parametrize("poles", POLES)
def test_place_is_python_controls(lin, poles):
    for a, b in [(lin.A, lin.B), lin.discretize(DT), _random_pair(7, 4, 2)]:
        np.testing.assert_array_equal(place(a, b, poles), control.place(a, b, poles))


@pytest.mark.parametrize("pair", [np.array([-30.0, -50.0]), np.array([-20.0 + 10j, -20.0 - 10j])])
def test_acker_is_python_controls(pair):
    a, b = _random_pair(3, 2, 1)
    np.testing.assert_array_equal(acker(a, b, pair), np.asarray(control.acker(a, b, pair)).ravel())


def test_acker_refuses_an_unreachable_pair():
    with pytest.raises(ValueError, match="not reachable"):
        acker(np.eye(2), np.array([[1.0], [1.0]]), [-1.0, -2.0])


WEIGHTS = [(np.diag([1e4, 1e4, 1.0, 1.0]), np.eye(2) * 1e-4), (np.diag([3e6, 1e5, 10.0, 2.0]), np.diag([1e-3, 5e-2]))]


@pytest.mark.parametrize("Q, R", WEIGHTS)
def test_lqr_and_dlqr_are_python_controls(lin, Q, R):
    K, S = lqr(lin.A, lin.B, Q, R)
    K_ct, S_ct, _ = control.lqr(lin.A, lin.B, Q, R)
    np.testing.assert_array_equal(K, K_ct)
    np.testing.assert_array_equal(S, S_ct)
    ad, bd = lin.discretize(DT)
    K, S = dlqr(ad, bd, Q, R)
    K_ct, S_ct, _ = control.dlqr(ad, bd, Q, R)
    np.testing.assert_array_equal(K, K_ct)
    np.testing.assert_array_equal(S, S_ct)
    for discrete in (False, True):  # and the design still solves its Riccati equation
        d = lqr_gains(lin, Q, R, discrete=discrete, dt=DT)
        if discrete:
            res = ad.T @ d.S @ ad - d.S - ad.T @ d.S @ bd @ d.K + Q
        else:
            res = lin.A.T @ d.S + d.S @ lin.A - d.S @ lin.B @ np.linalg.solve(R, lin.B.T @ d.S) + Q
        assert np.abs(res).max() < 1e-8 * max(1.0, np.abs(Q).max())


@pytest.mark.parametrize("dt", [1e-3, 5e-4, 0.02])
def test_discretize_is_python_controls_zoh(lin, dt):
    ad, bd = lin.discretize(dt)
    sysd = control.c2d(control.ss(lin.A, lin.B, np.eye(2 * lin.n), 0), dt, "zoh")
    np.testing.assert_array_equal(ad, sysd.A)
    np.testing.assert_array_equal(bd, sysd.B)


@pytest.mark.parametrize("per_joint", [False, True])
@pytest.mark.parametrize("discrete", [False, True])
def test_place_design_places_the_poles(lin, per_joint, discrete):
    """The designs built on these functions still put eig(A − BK) where asked (1e-6 relative)."""
    p = POLES[1]
    d = place_poles(lin, p, discrete=discrete, dt=DT, per_joint=per_joint)
    a, b = lin.discretize(DT) if discrete else (lin.A, lin.B)
    want = np.exp(p * DT) if discrete else p
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(a - b @ d.K)), np.sort(want.astype(complex)), rtol=1e-6)


def test_pole_placement_and_lqr_controllers_do_not_import_python_control():
    code = textwrap.dedent("""
        import sys
        import numpy as np
        from jointlab.arm.params import ArmParams
        from jointlab.control import make_controller
        from jointlab.control.design import linear_model, lqr_gains, place_poles
        from jointlab.experiments.runner import versions
        from jointlab.model.pinocchio_model import ControllerModel
        lin = linear_model(ArmParams())
        for discrete in (False, True):
            for per_joint in (False, True):
                place_poles(lin, [-1300.0, -1500.0, -1100.0, -1800.0], discrete=discrete, per_joint=per_joint)
            lqr_gains(lin, np.diag([1e4, 1e4, 1.0, 1.0]), 1e-4, discrete=discrete)
        model = ControllerModel.from_params(ArmParams())
        for name in ("pp", "pp_dr", "pp_sm", "lqr"):
            make_controller(name, {}, model, dt=1e-3)
        assert versions()["control"]
        print("control" in sys.modules)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"

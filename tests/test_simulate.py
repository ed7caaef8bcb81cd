"""The closed loop: logging, zero-order hold, divergence handling."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from jointlab.control import kernels, make_controller
from jointlab.errors import ConfigError
from jointlab.sim.metrics import run_metrics, settling_time
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.arm.params import ArmParams
from jointlab.plant.mujoco_plant import Plant
from jointlab.sim.references import Constant, report_eq27
from jointlab.sim import simulate


def test_rows_cover_zero_to_duration_and_joint_torque_is_gear_times_motor(plant, model):
    tr = simulate(plant, make_controller("pd", None, model, dt=1e-3), report_eq27(), duration=0.25, q0=np.zeros(2))[0]
    assert tr.t.shape == (251,) and tr.complete
    np.testing.assert_allclose(np.diff(tr.t), 1e-3, rtol=1e-12)
    np.testing.assert_allclose(tr.tau, tr.u * 4.0, rtol=0, atol=0)
    ref = report_eq27().sample(tr.t)
    np.testing.assert_array_equal(tr.qd, ref.q)
    cols = tr.columns()
    assert list(cols)[:3] == ["t", "q1", "q2"] and "tau2" in cols and "e1" in cols


def test_logged_torque_is_what_the_plant_received(plant, model):
    """Replaying the logged tau_m open loop on a fresh plant gives the same trajectory, bit for bit."""
    tr = simulate(plant, make_controller("pp_sm", None, model, dt=1e-3), report_eq27(), duration=0.2, q0=np.zeros(2))[0]
    fresh = Plant.from_params(ArmParams())
    fresh.reset(np.zeros(2))
    for k in range(tr.t.size - 1):
        np.testing.assert_array_equal(fresh.data.qpos, tr.q[k])
        fresh.step(tr.u[k])


def test_divergent_run_stops_with_step_and_time_and_keeps_rows(plant, model):
    # A pole placement with positive feedback: the gains are valid in form but flipped in sign.
    ctrl = make_controller("pd", {"kp": 1e6, "kd": 0.0}, model, dt=1e-3)
    ctrl.kp = -ctrl.kp  # an unstable law, as a user might build by hand
    tr = simulate(plant, ctrl, Constant((0.1, 0.1)), duration=5.0, q0=np.zeros(2))[0]
    assert not tr.complete
    assert "step" in tr.failure and "t =" in tr.failure and tr.failure_kind == "diverged"
    assert 0 < tr.t.size < 5001
    assert np.all(np.isfinite(tr.q)) and np.abs(tr.dq).max() <= 1e3
    assert not run_metrics(tr).complete


def test_nan_torque_is_a_classified_stop(plant, model):
    ctrl = make_controller("pd", None, model, dt=1e-3)
    ctrl.kp = np.array([np.nan, 1.0])
    tr = simulate(plant, ctrl, Constant((0.1, 0.1)), duration=1.0, q0=np.zeros(2))[0]
    assert not tr.complete and "non-finite torque at step 0" in tr.failure
    assert tr.failure_kind == "nonfinite_torque" and run_metrics(tr).failure == "nonfinite_torque"


def test_a_controller_that_raises_a_numerical_error_ends_only_its_run(plant, model):
    from jointlab.control.base import Controller
    from jointlab.control.open_loop import NoGains

    class Singular(Controller):
        name = "singular"
        gains_type = NoGains

        @staticmethod
        def law(p, k, x, out):
            if p.t[k] >= 0.1:
                raise np.linalg.LinAlgError("singular mass matrix")
            out[:] = 0.0

    tr = simulate(plant, Singular(NoGains(), model, dt=1e-3), Constant((0.1, 0.1)), duration=1.0, q0=np.zeros(2))[0]
    assert not tr.complete and tr.failure_kind == "controller_error"
    assert "LinAlgError: singular mass matrix at step 100, t = 0.100 s" in tr.failure
    assert tr.t.size == 100


def test_bad_duration_and_joint_count(plant, model):
    with pytest.raises(ConfigError, match="duration"):
        simulate(plant, make_controller("pd", None, model, dt=1e-3), Constant((0.0, 0.0)), duration=-1.0, q0=np.zeros(2))
    three = ControllerModel.from_params(ArmParams.planar(3))
    with pytest.raises(ConfigError, match="joint counts differ"):
        simulate(plant, make_controller("pd", None, three, dt=1e-3), Constant((0.0, 0.0)), duration=1.0, q0=np.zeros(2))


def test_settling_time_is_first_time_staying_inside_the_band():
    t = np.arange(6) * 0.1
    e = np.array([[1.0], [1e-4], [2e-3], [1e-4], [0.0], [0.0]])
    assert settling_time(t, e) == pytest.approx(0.3)
    assert np.isnan(settling_time(t, np.ones((6, 1))))


# --- the loop's shape: one row body, public APIs only ------------------------------------------------
SRC = Path(__file__).resolve().parents[1] / "src" / "jointlab"

#: Private internals of MuJoCo and Numba that a release may change without notice.
PRIVATE = ("._address", "_setconst_inputs", "CompileResultWAP", "WrapperAddressProtocol", ".overloads[", "].entry_point",
           "libmujoco", "ctypes.CDLL")


@pytest.mark.parametrize("needle", PRIVATE)
def test_no_private_mujoco_or_numba_internals_in_the_loop_controllers_and_plant(needle):
    files = [*(SRC / "sim").glob("*.py"), *(SRC / "control").glob("*.py"), *(SRC / "plant").glob("*.py"), SRC / "api.py"]
    found = [f"{path.relative_to(SRC)}:{i + 1}" for path in sorted(files)
             for i, line in enumerate(path.read_text(encoding="utf-8").splitlines()) if needle in line]
    assert found == [], f"{needle} used in {found}"


def test_every_function_of_the_loop_is_short():
    """No function or method in src/jointlab/sim/ is longer than 100 lines (decorators and docstring included)."""
    long = []
    for path in sorted((SRC / "sim").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                if node.end_lineno - first + 1 > 100:
                    long.append(f"{path.name}:{node.name} ({node.end_lineno - first + 1} lines)")
    assert long == []


def test_a_controller_failing_on_a_blocks_last_row_does_not_hold_back_the_others(plant, model):
    """A batch member whose law raises on the last row of a check block stops there; its neighbour
    goes on stepping every period, exactly as its own single run (no period skipped)."""
    from jointlab.sim.loop import CHECK_EVERY

    class Raises(type(make_controller("pd", None, model, dt=1e-3))):
        name = "pd_raises_late"

        @staticmethod
        def law(p, k, x, out):
            if k == CHECK_EVERY - 1:
                raise FloatingPointError("late")
            kernels.affine(k, x, out, p.G, p.ff)

    pd = make_controller("pd", None, model, dt=1e-3)
    bad = Raises(pd.gains, model, dt=1e-3)
    batch = simulate(plant, [pd, bad], report_eq27(), duration=0.2, q0=np.zeros(2))
    assert batch.failure_kinds[1] == "controller_error" and batch.kept[1] == CHECK_EVERY - 1
    alone = simulate(Plant.from_params(ArmParams()), pd, report_eq27(), duration=0.2, q0=np.zeros(2))[0]
    np.testing.assert_array_equal(batch.trajectory(0).q, alone.q)

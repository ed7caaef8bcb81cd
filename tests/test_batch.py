"""Batched simulation: each simulation of a batch is the single run of the same case.

One entry point (``simulate``) runs one controller (a batch of one, on ``mj_step``) and many (on
``mujoco.batch``): the same loop and the same law, so every member of a batch must equal its single
run bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from jointlab.control import REGISTRY, Controller, make_controller
from jointlab.errors import ConfigError
from jointlab.sim.metrics import run_metrics
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.arm.params import ArmParams, perturb
from jointlab.plant.mujoco_plant import Plant
from jointlab.sim.references import Constant, report_eq27
from jointlab.sim import simulate

DT = 1e-3
DURATION = 0.3
#: gains for each registered controller: the experiment files' where they differ from the defaults
GAINS = {
    "fbl": {"kp": 22500.0, "kd": 300.0},
    "pd": {"kp": 500.0, "kd": 100.0},
    "pid": {"kp": 1000.0, "ki": 1000.0, "kd": 200.0},
    "pd_g": {"kp": 500.0, "kd": 100.0},
    "pp": {"poles": [-13.0, -15.0, -11.0, -18.0]},
    "pp_dr": {"poles": [-13.0, -15.0, -11.0, -18.0]},
    "pp_sm": {"poles": [-13.0, -15.0, -11.0, -18.0], "gamma": 10.0, "ks": 300.0, "phi": 1.0},
    "lqr": {"Q": [1e4, 1e4, 10.0, 10.0], "R": 1.0},
    "model_comp": {},
    "zero": {},
}
EXTRA_VARIANTS = [
    ("pp", {"poles": [-13.0, -15.0, -11.0, -18.0], "reference_scaling": "kref", "design": "discrete"}),
    ("pp_sm", {"poles": [-13.0, -15.0, -11.0, -18.0], "disturbance_rejection": False}),
    ("lqr", {"Q": [1e4, 1e4, 10.0, 10.0], "R": 1.0, "disturbance_rejection": True}),
    # eq. 12's measured q̈ (a filter state in the law), in the same batch as the q̈_d ones
    ("pp_dr", {"poles": [-13.0, -15.0, -11.0, -18.0], "acceleration": "measured", "acceleration_cutoff_hz": 10.0}),
    ("pp_sm", {"poles": [-13.0, -15.0, -11.0, -18.0], "gamma": 10.0, "ks": 300.0, "phi": 1.0, "acceleration": "measured"}),
    ("lqr", {"Q": [1e4, 1e4, 10.0, 10.0], "R": 1.0, "disturbance_rejection": True, "acceleration": "measured"}),
]


def assert_same(single, batched):
    """Bit for bit: the same rows, the same numbers, the same stop."""
    assert batched.complete == single.complete and batched.failure == single.failure
    assert batched.failure_kind == single.failure_kind
    assert batched.t.shape == single.t.shape
    for name in ("t", "q", "dq", "qd", "dqd", "u", "tau"):
        np.testing.assert_array_equal(getattr(batched, name), getattr(single, name), err_msg=name)
    assert sorted(batched.extras) == sorted(single.extras)
    for name in single.extras:
        np.testing.assert_array_equal(batched.extras[name], single.extras[name], err_msg=name)


def cases(arm):
    """(controller type, gains, controller-side arm): nominal and mismatched models."""
    out = []
    for i, (name, gains) in enumerate(list(GAINS.items()) + EXTRA_VARIANTS):
        out.append((name, gains, arm))
        out.append((name, gains, perturb(arm, 0.3, seed=i)))
    return out


def test_every_registered_controller_is_covered():
    assert set(GAINS) == set(REGISTRY)


@pytest.mark.parametrize("reference", [Constant((1.2, -0.8)), report_eq27()], ids=["regulation", "tracking"])
def test_mixed_batch_equals_single_runs_for_every_controller_and_mismatch(arm, reference):
    specs = cases(arm)
    models = [ControllerModel.from_params(a) for _, _, a in specs]
    batch_ctrls = [make_controller(n, g, m, dt=DT) for (n, g, _), m in zip(specs, models)]
    res = simulate(Plant.from_params(arm), batch_ctrls, reference, duration=DURATION, q0=np.zeros(2))
    assert res.nsim == len(res) == len(specs) and res.complete.all()
    for i, ((name, gains, _), m) in enumerate(zip(specs, models)):
        single = simulate(Plant.from_params(arm), make_controller(name, gains, m, dt=DT), reference,
                          duration=DURATION, q0=np.zeros(2))[0]
        assert_same(single, res.trajectory(i))


@pytest.mark.parametrize("name", ["pp", "pp_dr", "pd", "fbl"])
def test_per_simulation_gear_ratios_equal_plants_built_with_them(arm, name):
    gears = [1.0, 4.0, 17.0, 100.0]
    arms = [arm.replace(gear_ratios=(g, g)) for g in gears]  # J_m fixed: armature follows K_r²
    ctrls = [make_controller(name, GAINS[name], ControllerModel.from_params(a), dt=DT) for a in arms]
    fields = {
        "actuator_gear": np.stack([np.column_stack([a.gear_ratios, np.zeros((2, 5))]) for a in arms]),
        "dof_armature": np.stack([a.armature for a in arms]),
    }
    res = simulate(Plant.from_params(arm), ctrls, report_eq27(), duration=DURATION, q0=np.zeros(2),
                         plant_fields=fields)
    np.testing.assert_array_equal(res.gear, np.array([[g, g] for g in gears]))
    for i, a in enumerate(arms):
        single = simulate(Plant.from_params(a), make_controller(name, GAINS[name], ControllerModel.from_params(a), dt=DT),
                          report_eq27(), duration=DURATION, q0=np.zeros(2))[0]
        assert_same(single, res.trajectory(i))


def test_per_simulation_initial_states_and_references(arm, model):
    q0 = np.array([[0.0, 0.0], [0.3, -0.2], [-1.0, 0.5]])
    refs = [Constant((0.5, 0.5)), report_eq27(), Constant((-0.5, 1.0))]
    ctrls = [make_controller("pp_sm", GAINS["pp_sm"], model, dt=DT) for _ in refs]
    res = simulate(Plant.from_params(arm), ctrls, refs, duration=DURATION, q0=q0, dq0=np.ones(2))
    for i in range(3):
        single = simulate(Plant.from_params(arm), make_controller("pp_sm", GAINS["pp_sm"], model, dt=DT), refs[i],
                          duration=DURATION, q0=q0[i], dq0=np.ones(2))[0]
        assert_same(single, res.trajectory(i))


def unstable_pd(model):
    ctrl = make_controller("pd", {"kp": 1e6, "kd": 0.0}, model, dt=DT)
    ctrl.kp = -ctrl.kp  # positive feedback: diverges within tens of steps
    return ctrl


def test_a_diverging_simulation_is_frozen_and_the_others_continue(arm, model):
    good = [make_controller(n, GAINS[n], model, dt=DT) for n in ("pp", "fbl", "pd")]
    ctrls = [good[0], unstable_pd(model), good[1], good[2]]
    ref = Constant((0.1, 0.1))
    res = simulate(Plant.from_params(arm), ctrls, ref, duration=1.0, q0=np.zeros(2))
    assert res.complete.tolist() == [True, False, True, True]
    lone = simulate(Plant.from_params(arm), unstable_pd(model), ref, duration=1.0, q0=np.zeros(2))[0]
    assert not lone.complete
    assert_same(lone, res.trajectory(1))  # same stop, same step, same rows
    assert res.failure_kinds[1] == "diverged" and "step" in res.failures[1]
    for i, c in zip((0, 2, 3), good):
        single = simulate(Plant.from_params(arm), make_controller(c.name, GAINS[c.name], model, dt=DT), ref,
                          duration=1.0, q0=np.zeros(2))[0]
        assert_same(single, res.trajectory(i))


def test_non_finite_torque_and_raising_controller_end_only_their_run(arm, model):
    nan_pd = make_controller("pd", None, model, dt=DT)
    nan_pd.kp = np.array([np.nan, 1.0])

    class Raises(Controller):
        name = "raises"
        gains_type = REGISTRY["zero"].gains_type

        @staticmethod
        def law(p, k, x, out):
            if p.t[k] > 0.05:
                raise np.linalg.LinAlgError("singular")
            out[:] = 0.0

    boom = Raises(Raises.gains_type(), model, dt=DT)
    ok = make_controller("pp", GAINS["pp"], model, dt=DT)
    res = simulate(Plant.from_params(arm), [nan_pd, boom, ok], Constant((0.1, 0.1)), duration=0.2, q0=np.zeros(2))
    assert res.failure_kinds == ["nonfinite_torque", "controller_error", None]
    assert "non-finite torque at step 0" in res.failures[0] and "LinAlgError" in res.failures[1]
    assert res.kept.tolist() == [0, 51, 201]


def test_summary_equals_metrics_of_the_full_trajectories(arm, model):
    ctrls = [make_controller(n, GAINS[n], model, dt=DT) for n in ("fbl", "pd", "pp_dr")] + [unstable_pd(model)]
    plant = Plant.from_params(arm)
    full = simulate(plant, ctrls, report_eq27(), duration=0.5, q0=np.zeros(2))
    stream = simulate(plant, ctrls, report_eq27(), duration=0.5, q0=np.zeros(2), keep="summaries").summaries()
    for i, s in enumerate(stream):
        traj = full.trajectory(i)
        m = run_metrics(traj)
        assert s.complete == traj.complete and s.metrics.complete == m.complete and s.metrics.failure == m.failure
        for field in ("max_error", "final_error", "settling_time", "effort", "peak_torque"):
            np.testing.assert_allclose(getattr(s.metrics, field), getattr(m, field), rtol=1e-12, err_msg=field)
        np.testing.assert_allclose(s.metrics.rms_error, m.rms_error, rtol=1e-12)
        np.testing.assert_allclose(s.peak_motor_speed, np.max(np.abs(traj.dq) * 4.0), rtol=1e-12)
    assert stream[3].fail_step == full.kept[3] and stream[3].fail_time == pytest.approx(full.kept[3] * DT)
    # NaN-aware equality of records: compare their reprs
    assert [repr(s.metrics) for s in full.summaries()] == [repr(run_metrics(full.trajectory(i))) for i in range(4)]


def test_summary_of_a_limited_plant_and_a_settled_run_is_the_metrics_of_the_full_trajectory(arm, model):
    """Saturated fractions, a settling time that is a real time (regulation that settles) and one
    that is NaN (a run that never settles), streamed and from the full trajectory alike."""
    from jointlab.plant.options import PlantOptions

    plant = Plant.from_params(arm, options=PlantOptions(torque_limit=60.0))
    ctrls = [make_controller("fbl", {"kp": 400.0, "kd": 40.0}, model, dt=DT), make_controller("pid", None, model, dt=DT),
             make_controller("pd", {"kp": 50.0, "kd": 5.0}, model, dt=DT)]
    ref, args = Constant((np.pi / 4, -np.pi / 4)), dict(duration=1.5, q0=np.zeros(2))
    full = simulate(plant, ctrls, ref, **args)
    stream = simulate(plant, ctrls, ref, keep="summaries", **args).summaries()
    settle = [s.metrics.settling_time for s in stream]
    assert np.isfinite(settle[0]) and 0.0 < settle[0] < 1.5 and np.isnan(settle[2])
    assert max(stream[1].metrics.saturated) > 0.0
    for i, s in enumerate(stream):
        m = run_metrics(full.trajectory(i))
        assert s.metrics.saturated == m.saturated and s.metrics.complete == m.complete
        for name in ("max_error", "final_error", "peak_torque"):
            assert getattr(s.metrics, name) == getattr(m, name), name
        np.testing.assert_equal(s.metrics.settling_time, m.settling_time)
        np.testing.assert_allclose(s.metrics.effort, m.effort, rtol=1e-12)
        np.testing.assert_allclose(s.metrics.rms_error, m.rms_error, rtol=1e-12)


def test_bad_inputs_raise_config_errors(arm, model):
    plant = Plant.from_params(arm)
    ctrl = make_controller("pd", None, model, dt=DT)
    with pytest.raises(ConfigError, match="controllers: expected 1 to"):
        simulate(plant, [], Constant((0.0, 0.0)), duration=0.1, q0=np.zeros(2))
    with pytest.raises(ConfigError, match="q0: expected shape"):
        simulate(plant, [ctrl], Constant((0.0, 0.0)), duration=0.1, q0=np.zeros(3))
    with pytest.raises(ConfigError, match="duration"):
        simulate(plant, [ctrl], Constant((0.0, 0.0)), duration=-1.0, q0=np.zeros(2))
    with pytest.raises(ConfigError, match="reference: expected one reference or 2"):
        simulate(plant, [ctrl, ctrl], [Constant((0.0, 0.0))] * 3, duration=0.1, q0=np.zeros(2))
    with pytest.raises(ConfigError, match="plant_fields.dof_armature: expected shape"):
        simulate(plant, [ctrl], Constant((0.0, 0.0)), duration=0.1, q0=np.zeros(2),
                       plant_fields={"dof_armature": np.zeros(5)})
    three = ControllerModel.from_params(ArmParams.planar(3))
    with pytest.raises(ConfigError, match="joint counts differ"):
        simulate(plant, [make_controller("pd", None, three, dt=DT)], Constant((0.0, 0.0)), duration=0.1, q0=np.zeros(2))


def test_a_batch_keeps_mujocos_warnings_in_its_runs_not_on_stderr(capfd):
    """MuJoCo's own warning (a huge control it zeroes) ends the run, named in its failure, and is
    not printed: a sweep's workers leave stderr to jointlab's one-line messages."""
    from jointlab.sim.references import Constant

    arm = ArmParams()
    model = ControllerModel.from_params(arm)
    huge = make_controller("pd", {"kp": 1e13, "kd": 0.0}, model, dt=DT)
    fine = make_controller("pd", {"kp": 500.0, "kd": 100.0}, model, dt=DT)
    res = simulate(Plant.from_params(arm), [huge, fine], Constant((1.0, -1.0)), duration=0.05, q0=np.zeros(2))
    assert not res.trajectory(0).complete and "MuJoCo" in res.trajectory(0).failure
    assert res.trajectory(1).complete
    assert "WARNING" not in capfd.readouterr().err


def test_one_controller_is_a_batch_of_one(arm, model):
    """``simulate(plant, ctrl, ...)`` and ``simulate(plant, [ctrl], ...)`` give the same runs: one
    member, the same rows and the same stop, kept whole or as summaries."""
    ctrl = make_controller("pp_dr", GAINS["pp_dr"], model, dt=DT)
    args = dict(duration=DURATION, q0=np.zeros(2))
    one, listed = simulate(Plant.from_params(arm), ctrl, report_eq27(), **args), simulate(Plant.from_params(arm), [ctrl], report_eq27(), **args)
    assert len(one) == len(listed) == 1 and one.complete.tolist() == listed.complete.tolist() == [True]
    assert_same(one[0], listed[0])
    assert_same(one[-1], listed.trajectory(0))
    assert [t.t.size for t in one] == [round(DURATION / DT) + 1]
    np.testing.assert_array_equal(one.gear, listed.gear)
    a = simulate(Plant.from_params(arm), ctrl, report_eq27(), keep="summaries", **args).summaries()
    b = simulate(Plant.from_params(arm), [ctrl], report_eq27(), keep="summaries", **args).summaries()
    assert repr(a) == repr(b) and len(a) == 1
    with pytest.raises(IndexError, match=r"runs\[1\]: expected a member index in \[0, 1\)"):
        one[1]


def test_a_run_that_kept_summaries_refuses_its_rows_in_one_line(arm, model):
    ctrls = [make_controller(n, GAINS[n], model, dt=DT) for n in ("pd", "pp")]
    runs = simulate(Plant.from_params(arm), ctrls, Constant((0.1, 0.1)), duration=0.05, q0=np.zeros(2), keep="summaries")
    assert len(runs) == 2 and runs.complete.tolist() == [True, True] and runs.q is None
    assert [s.metrics.complete for s in runs.summaries()] == [True, True]
    for get in (lambda: runs[1], lambda: runs.trajectory(1), lambda: list(runs)):
        with pytest.raises(ConfigError, match=r"^runs\[\d\]: these runs kept summaries only \(keep='summaries'\): "
                                              r"simulate with keep='trajectories' for a member's rows$") as err:
            get()
        assert "\n" not in str(err.value)


@pytest.mark.parametrize("kwargs, message", [
    ({"keep": "rows"}, r"^keep: expected one of 'trajectories', 'summaries', got 'rows'$"),
    ({"nthread": -1}, r"^nthread: expected a whole number >= 0 \(0: all cores\), got -1$"),
    ({"band": 0.0}, r"^band: expected a number > 0, got 0.0$"),
    ({"max_speed": float("nan")}, r"^max_speed: expected a number > 0, got nan$"),
    ({"q0": "up"}, r"^q0: expected numbers, shape \(2,\) or \(1, 2\), got 'up'$"),
])
def test_bad_options_of_the_entry_point_are_one_line(arm, model, kwargs, message):
    ctrl = make_controller("pd", None, model, dt=DT)
    args = {"duration": 0.01, "q0": np.zeros(2), **kwargs}
    with pytest.raises(ConfigError, match=message):
        simulate(Plant.from_params(arm), ctrl, Constant((0.0, 0.0)), **args)
    with pytest.raises(ConfigError, match=r"^controllers: expected a Controller or a sequence of them, got str$"):
        simulate(Plant.from_params(arm), "pd", Constant((0.0, 0.0)), duration=0.01, q0=np.zeros(2))


def test_a_member_whose_state_mujoco_resets_stops_as_its_single_run(arm, model):
    """MuJoCo resets a state it finds bad (here a velocity beyond its bound) and counts a warning,
    without raising, in a batch as in mj_step: the member stops, named as its single run is, and
    the others go on; before, a batch member was reset and ran on, "complete"."""
    zero = make_controller("zero", None, model, dt=DT)
    ok = make_controller("pd", GAINS["pd"], model, dt=DT)
    dq0 = np.array([[0.0, 0.0], [1e11, 0.0], [0.0, 0.0]])
    args = dict(duration=0.2, q0=np.zeros(2), max_speed=float("inf"))
    res = simulate(Plant.from_params(arm), [ok, zero, ok], Constant((0.1, 0.1)), dq0=dq0, **args)
    lone = simulate(Plant.from_params(arm), zero, Constant((0.1, 0.1)), dq0=dq0[1], **args)[0]
    assert not lone.complete and lone.failure_kind.startswith("mujoco_bad") and "mjWARN_BAD" in lone.failure
    assert res.complete.tolist() == [True, False, True]
    assert_same(lone, res[1])
    assert_same(simulate(Plant.from_params(arm), ok, Constant((0.1, 0.1)), dq0=dq0[0], **args)[0], res[2])


def test_on_the_ladders_half_millisecond_elastic_rung_a_reset_fbl_run_stops_in_a_batch_too(arm, model):
    """The realism ladder's 0.5 ms elastic rung (1e5 N·m/rad springs, RK4 in 2 substeps): fbl's
    regulation asks for accelerations MuJoCo resets (mjWARN_BADQACC) at once; pd runs on."""
    from jointlab.plant.options import PlantOptions

    opts = PlantOptions(control_period=5e-4, integrator="RK4", substeps=2, joint_stiffness=(1e5,), joint_damping=(12.6491,))
    dt = opts.control_period
    ctrls = [make_controller("fbl", GAINS["fbl"], model, dt=dt), make_controller("pd", GAINS["pd"], model, dt=dt)]
    goal, args = Constant((np.pi / 2, -np.pi / 2)), dict(duration=0.1, q0=np.zeros(2))
    res = simulate(Plant.from_params(arm, options=opts), ctrls, goal, **args)
    for i, c in enumerate(ctrls):
        alone = simulate(Plant.from_params(arm, options=opts), make_controller(c.name, GAINS[c.name], model, dt=dt), goal,
                         **args)[0]
        assert_same(alone, res[i])
    assert res.failure_kinds == ["mujoco_badqacc", None]

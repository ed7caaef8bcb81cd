"""The realism ladder, one switch at a time, each against physics: torque and speed limits,
encoders and noise, velocity by difference, delay, dry friction, elastic joints, payload."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from jointlab.arm.params import ArmParams
from jointlab.control import make_controller
from jointlab.errors import ConfigError
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.plant.mujoco_plant import Plant
from jointlab.plant.options import PlantOptions
from jointlab.plant.sensors import Sensors
from jointlab.sim import simulate
from jointlab.sim.metrics import run_metrics
from jointlab.sim.references import Constant, report_eq27

ARM = ArmParams()
GOAL = Constant((math.pi / 2, -math.pi / 2))


def run(options: PlantOptions, name="pd", gains=None, *, arm=ARM, duration=1.0, ref=GOAL, q0=(0.0, 0.0)):
    plant = Plant.from_params(arm, options=options)
    ctrl = make_controller(name, gains, ControllerModel.from_params(arm), dt=plant.control_period)
    return simulate(plant, ctrl, ref, duration=duration, q0=np.array(q0))[0]


def test_the_ideal_plant_adds_no_columns():
    tr = run(PlantOptions(), duration=0.05)
    assert tr.q_meas is None and tr.u_cmd is None and tr.q_motor is None and tr.saturated is None
    assert not any(c.startswith(("q_meas", "u_cmd", "q_motor")) for c in tr.columns())


def test_torque_limit_is_never_exceeded_and_its_saturation_reported():
    limit = 5.0
    tr = run(PlantOptions(torque_limit=limit), gains={"kp": 2000.0, "kd": 200.0})
    assert np.abs(tr.u).max() <= limit
    assert np.abs(tr.u_cmd).max() > 10 * limit  # the law asked for far more
    np.testing.assert_array_equal(tr.u, np.clip(tr.u_cmd, -limit, limit))
    np.testing.assert_array_equal(tr.saturated, np.abs(tr.u_cmd) > limit)
    m = run_metrics(tr)
    assert len(m.saturated) == 2 and 0 < m.saturated[0] <= 1
    assert "saturated1" in m.row()


def test_the_torque_speed_line_bounds_the_torque_in_the_direction_of_motion():
    limit, no_load = 20.0, 50.0
    tr = run(PlantOptions(torque_limit=limit, speed_limit=no_load), gains={"kp": 5000.0, "kd": 10.0})
    omega = tr.dq * ARM.gear_ratios  # motor speed [rad/s]
    upper = np.minimum(limit, limit * (1 - omega / no_load))
    lower = np.maximum(-limit, -limit * (1 + omega / no_load))
    assert np.all(tr.u <= np.maximum(upper, -limit) + 1e-12) and np.all(tr.u >= np.minimum(lower, limit) - 1e-12)
    assert np.abs(omega).max() > 0.5 * no_load  # the line was reached, not just the stall torque


def test_encoder_readings_are_whole_steps_of_two_pi_over_counts_times_gear():
    counts = 1024
    tr = run(PlantOptions(encoder_counts=counts))
    step = 2 * math.pi / (counts * np.asarray(ARM.gear_ratios))
    ticks = tr.q_meas / step
    np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)
    assert np.abs(tr.q_meas - tr.q).max() <= step.max() / 2 * (1 + 1e-9)
    assert len(np.unique(np.round(ticks[:, 0]))) > 100  # it moved through many steps


def test_position_noise_has_the_given_spread_and_is_reproducible():
    sigma = 1e-3
    tr = run(PlantOptions(position_noise=sigma, seed=3), duration=2.0)
    err = tr.q_meas - tr.q
    assert abs(err.std() - sigma) < 0.05 * sigma and abs(err.mean()) < 0.1 * sigma
    again = run(PlantOptions(position_noise=sigma, seed=3), duration=2.0)
    np.testing.assert_array_equal(again.q_meas, tr.q_meas)


def test_velocity_by_difference_and_its_low_pass():
    """On a ramp the backward difference is the slope; the first-order filter's step response
    reaches 1 − e⁻¹ of it after 1/(2π f_c)."""
    dt, fc, slope = 1e-3, 10.0, 0.7
    s = Sensors(PlantOptions(velocity="difference", velocity_cutoff_hz=fc), np.array([1.0]), dt, 1)
    out = np.zeros((1, 2))
    tau = 1 / (2 * math.pi * fc)
    readings = []
    for k in range(400):
        s.measure(np.array([[slope * k * dt]]), np.zeros((1, 1)), out)
        readings.append(out[0, 1])
    k_tau = int(round(tau / dt))
    assert readings[k_tau] == pytest.approx(slope * (1 - math.exp(-1)), rel=0.02)
    assert readings[-1] == pytest.approx(slope, rel=1e-6)
    raw = Sensors(PlantOptions(velocity="difference"), np.array([1.0]), dt, 1)
    raw.measure(np.array([[0.0]]), np.zeros((1, 1)), out)
    raw.measure(np.array([[slope * dt]]), np.zeros((1, 1)), out)
    assert out[0, 1] == pytest.approx(slope)


def test_a_controller_on_differenced_velocity_still_regulates():
    tr = run(PlantOptions(encoder_counts=4096, velocity="difference", velocity_cutoff_hz=100.0), "pp_dr", duration=3.0)
    assert tr.complete and np.abs(tr.e[-1]).max() < 1e-2


@pytest.mark.parametrize("delay", [1, 3])
def test_delay_shifts_the_applied_torque_by_exactly_that_many_periods(delay):
    tr = run(PlantOptions(delay_periods=delay), duration=0.3)
    np.testing.assert_array_equal(tr.u[:delay], 0.0)
    np.testing.assert_array_equal(tr.u[delay:], tr.u_cmd[:-delay])


def test_dry_friction_holds_the_arm_below_its_breakaway_torque_and_not_above():
    plant = Plant.from_params(ARM)
    plant.reset(np.zeros(2))
    hold = np.abs(plant.gravity())  # the gravity torque at the horizontal [N·m]
    for factor, moves in ((1.2, False), (0.8, True)):
        tr = run(PlantOptions(coulomb=tuple(factor * hold)), "zero", duration=2.0, ref=Constant((0.0, 0.0)))
        moved = np.abs(tr.q).max()
        # held: what is left is the no-slip solver's residual creep, far below any encoder step
        assert (moved > 0.1) if moves else (moved < 1e-5), (factor, moved)


def test_an_elastic_joint_oscillates_at_the_spring_inertia_frequency():
    """One joint, no gravity, no friction: rotor and link on a spring k swing at ω² = k(1/J_r + 1/J_l)."""
    arm = ArmParams.planar(1, gravity=0.0, viscous_friction=(0.0,))
    k = 2000.0
    plant = Plant.from_params(arm, options=PlantOptions(joint_stiffness=k, substeps=20, integrator="RK4"))
    m, d = plant.model, plant.data
    mujoco.mj_resetData(m, d)
    d.qpos[plant.rotor_adr] = 0.01  # the rotor twisted against the link
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    j_link, j_rotor = M[plant.link_adr[0], plant.link_adr[0]], M[plant.rotor_adr[0], plant.rotor_adr[0]]
    omega = math.sqrt(k * (1 / j_rotor + 1 / j_link))
    twist = []
    for _ in range(4000):
        mujoco.mj_step(m, d)
        twist.append(d.qpos[plant.rotor_adr[0]] - d.qpos[plant.link_adr[0]])
    twist = np.asarray(twist)
    crossings = np.flatnonzero(np.diff(np.sign(twist)) != 0)
    period = 2 * np.mean(np.diff(crossings)) * m.opt.timestep
    assert period == pytest.approx(2 * math.pi / omega, rel=1e-3)


def test_with_elastic_joints_the_encoder_reads_the_rotor_and_the_loop_logs_both():
    tr = run(PlantOptions(joint_stiffness=(5e4, 2e4), joint_damping=(20.0, 10.0)), "pd", duration=1.0)
    assert tr.complete and tr.q_motor is not None
    np.testing.assert_array_equal(tr.q_meas, tr.q_motor)  # exact sensing of the rotor
    assert np.abs(tr.q_motor - tr.q).max() > 1e-5  # the spring twists under load
    assert "q_motor1" in tr.columns() and "q_meas2" in tr.columns()


def test_a_payload_shifts_gravity_by_m_g_r():
    mass = 3.0
    bare, loaded = Plant.from_params(ARM), Plant.from_params(ARM, options=PlantOptions(payload={"mass": mass}))
    q = np.array([0.3, -0.4])
    bare.reset(q)
    loaded.reset(q)
    l1, l2 = ARM.lengths
    g = ARM.gravity
    # the tip at x = l1 cos q1 + l2 cos(q1 + q2): its weight's moment about each joint
    expected = mass * g * np.array([l1 * math.cos(q[0]) + l2 * math.cos(q[0] + q[1]), l2 * math.cos(q[0] + q[1])])
    np.testing.assert_allclose(np.abs(loaded.gravity() - bare.gravity()), expected, rtol=1e-9)


def test_pid_holds_its_integral_where_the_drive_is_limited_and_the_error_pushes_further():
    from jointlab.control.base import stack_setups
    from jointlab.sim.references import ReferenceSamples

    model = ControllerModel.from_params(ARM)
    ctrl = make_controller("pid", {"kp": 100.0, "ki": 100.0, "kd": 10.0}, model, dt=1e-3)
    ref = ReferenceSamples(t=np.array([0.0]), q=np.array([[1.0, -1.0]]), dq=np.zeros((1, 2)), ddq=np.zeros((1, 2)))
    p = stack_setups([ctrl], [ref], rows=1)
    p.saturated = np.array([[True, True]])
    p.saturating = True
    p.x[:] = 0.0  # e = (1, -1): joint 1 pushes the command up, joint 2 down
    p.integral[:] = [[0.0, 0.5]]
    type(ctrl).law(p, 0, p.x, p.u)
    # joint 1: e > 0 and u > 0, saturated: held. joint 2: u = (−100 + 50)/K_r < 0, e < 0: also held
    np.testing.assert_array_equal(p.integral, [[0.0, 0.5]])
    p.integral[:] = [[0.0, 3.0]]  # now joint 2's command is positive while e < 0: it integrates back
    type(ctrl).law(p, 0, p.x, p.u)
    np.testing.assert_allclose(p.integral, [[0.0, 3.0 - 1e-3]], rtol=1e-12)


def test_pid_does_not_wind_up_while_saturated():
    """A drive above the gravity load but too weak for the transient: with conditional integration
    the arm reaches q_d with a bounded overshoot and settles (integrating on, this case overshoots
    by about a radian)."""
    gains = {"kp": 1000.0, "ki": 2000.0, "kd": 200.0, "integral_limit": 100.0}
    held = run(PlantOptions(torque_limit=65.0), "pid", gains, duration=4.0)
    assert held.saturated[:, 0].mean() > 0.05  # the drive was limited for a real part of the run
    assert (held.q[:, 0] - math.pi / 2).max() < 0.3
    assert np.abs(held.e[-1]).max() < 1e-3


def test_pp_dr_keeps_no_memory_of_saturation():
    """pp_dr has no integrator: once the drive is out of saturation its command is the law on the
    state (nothing accumulated while limited)."""
    arm = ARM
    plant = Plant.from_params(arm, options=PlantOptions(torque_limit=60.0))  # above the 49 N·m gravity load
    model = ControllerModel.from_params(arm)
    ctrl = make_controller("pp_dr", None, model, dt=plant.control_period)
    tr = simulate(plant, ctrl, GOAL, duration=2.0, q0=np.zeros(2))[0]
    free = np.flatnonzero(~tr.saturated.any(axis=1))
    k = int(free[free > np.flatnonzero(tr.saturated.any(axis=1)).min()][0])
    fresh = ctrl.compute(tr.t[k], tr.q[k], tr.dq[k], tr.qd[k], tr.dqd[k], np.zeros(2))
    np.testing.assert_allclose(tr.u_cmd[k], fresh, rtol=1e-12, atol=1e-12)


def test_a_batch_of_realistic_plants_is_its_single_runs():
    opts = PlantOptions(torque_limit=8.0, encoder_counts=2048, position_noise=1e-4, velocity="difference",
                        velocity_cutoff_hz=200.0, delay_periods=1, coulomb=0.5, joint_stiffness=3e4)
    plant = Plant.from_params(ARM, options=opts)
    model = ControllerModel.from_params(ARM)
    ctrls = [make_controller(name, None, model, dt=plant.control_period) for name in ("pd", "pp", "fbl")]
    batch = simulate(plant, ctrls, report_eq27(), duration=0.5, q0=np.zeros(2))
    for i, c in enumerate(ctrls):
        single = simulate(Plant.from_params(ARM, options=opts), c, report_eq27(), duration=0.5, q0=np.zeros(2))[0]
        member = batch.trajectory(i)
        for name in ("q", "dq", "u", "q_meas", "dq_meas", "u_cmd", "q_motor", "saturated"):
            np.testing.assert_array_equal(getattr(member, name), getattr(single, name), err_msg=f"{c.name} {name}")


@pytest.mark.parametrize("table, match", [
    ({"torque_limit": [1.0, 2.0, 3.0]}, r"plant\.torque_limit: expected one number or 2"),
    ({"torque_limit": -1.0}, r"plant\.torque_limit: expected positive"),
    ({"speed_limit": 10.0}, r"plant\.speed_limit: needs plant\.torque_limit"),
    ({"encoder_counts": 100.5}, r"plant\.encoder_counts: expected whole counts"),
    ({"velocity": "filtered"}, r"plant\.velocity: expected one of exact, difference"),
    ({"velocity_cutoff_hz": 10.0}, r'plant\.velocity_cutoff_hz: .*needs velocity = "difference"'),
    ({"delay_periods": -1}, r"plant\.delay_periods"),
    ({"joint_damping": 1.0}, r"plant\.joint_damping: .*needs plant\.joint_stiffness"),
    ({"payload": {"mass": 0}}, r"plant\.payload\.mass: expected a mass > 0"),
    ({"payload": {"mass": 1, "offset": [1, 2]}}, r"plant\.payload\.offset: expected 3"),
    ({"position_noise": float("inf")}, r"plant\.position_noise"),
])
def test_bad_realism_keys_name_the_key(table, match):
    with pytest.raises(ConfigError, match=match):
        Plant.from_params(ARM, options=PlantOptions.from_mapping(table))


def test_a_drive_too_weak_for_the_gravity_load_is_reported_before_the_run():
    from jointlab.plant.safety import check_plant

    plant = Plant.from_params(ARM, options=PlantOptions(torque_limit=(30.0, 30.0)))
    findings = check_plant(plant, np.zeros((1, 2)))
    bare = Plant.from_params(ARM)
    bare.reset(np.zeros(2))
    need = np.abs(bare.gravity()) / np.asarray(ARM.gear_ratios)  # motor-side holding torque [N·m]
    assert need[0] > 30.0 > need[1]  # joint 1 cannot hold, joint 2 can
    assert len(findings) == 1 and "joint 1" in findings[0] and "cannot hold the arm" in findings[0]
    assert f"takes {need[0]:.4g} N·m" in findings[0]
    assert check_plant(Plant.from_params(ARM, options=PlantOptions(torque_limit=60.0)), np.zeros((1, 2))) == []


def test_a_spring_too_stiff_for_the_physics_step_is_refused_with_the_substeps_it_needs():
    from jointlab.plant.safety import check_plant

    stiff = PlantOptions(joint_stiffness=1e7, integrator="RK4")
    with pytest.raises(ConfigError, match=r"plant\.substeps: joint \d's spring .* Hz .*ω·h = .* use substeps >= \d+"):
        check_plant(Plant.from_params(ARM, options=stiff), np.zeros((1, 2)))
    fine = dataclasses.replace(stiff, substeps=200)
    assert check_plant(Plant.from_params(ARM, options=fine), np.zeros((1, 2))) == []


# --- the torque limit is enforced once; sensor noise is drawn per member ------------------------------------
def test_the_torque_limit_is_the_drives_alone_not_also_mujocos():
    """The MJCF carries no ctrlrange: the drive model limits the torque (and records where), once."""
    plant = Plant.from_params(ARM, options=PlantOptions(torque_limit=30.0))
    assert np.all(plant.model.actuator_ctrllimited == 0)
    tr = run(PlantOptions(torque_limit=30.0), gains={"kp": 2000.0, "kd": 200.0}, duration=0.3)
    assert np.abs(tr.u).max() <= 30.0 and np.abs(tr.u_cmd).max() > 30.0
    np.testing.assert_array_equal(tr.u, np.clip(tr.u_cmd, -30.0, 30.0))
    np.testing.assert_array_equal(tr.saturated, np.abs(tr.u_cmd) > 30.0)


NOISY = PlantOptions(position_noise=1e-3, seed=7)


def _noisy_case(keys, size=3, duration=0.1):
    plant = Plant.from_params(ARM, options=NOISY)
    ctrl = make_controller("pd", None, ControllerModel.from_params(ARM), dt=plant.control_period)
    args = dict(duration=duration, q0=np.zeros(2))
    batch = simulate(plant, [ctrl] * size, GOAL, noise_keys=keys, **args)
    return plant, ctrl, args, batch


def test_monte_carlo_members_with_their_own_keys_read_their_own_noise_and_equal_their_single_runs():
    plant, ctrl, args, batch = _noisy_case([1, 2, 1])
    members = [batch.trajectory(i) for i in range(3)]
    noise = [m.q_meas - m.q for m in members]
    assert np.abs(noise[1] - noise[0]).max() > 1e-4  # two draws: two noise sequences
    np.testing.assert_array_equal(members[2].q_meas, members[0].q_meas)  # one key: one sequence
    for key, member in zip((1, 2), members[:2]):
        alone = simulate(plant, ctrl, GOAL, noise_keys=[key], **args)[0]
        for name in ("q", "q_meas", "u"):
            np.testing.assert_array_equal(getattr(member, name), getattr(alone, name), err_msg=f"key {key}: {name}")


def test_noise_is_gaussian_from_the_seed_alone_without_a_key():
    """Without keys every member reads the noise of default_rng(seed), as a single run does."""
    plant, ctrl, args, batch = _noisy_case(None)
    alone = simulate(plant, ctrl, GOAL, **args)[0]
    first = np.random.default_rng(NOISY.seed).normal(0.0, NOISY.position_noise, size=2)
    np.testing.assert_array_equal(alone.q_meas[0] - alone.q[0], first)
    for i in range(batch.nsim):
        np.testing.assert_array_equal(batch.trajectory(i).q_meas, alone.q_meas)
    draws = (alone.q_meas - alone.q).ravel()
    assert abs(draws.std() / NOISY.position_noise - 1.0) < 0.15 and abs(draws.mean()) < 3e-4


@pytest.mark.parametrize("keys, message", [
    ([1, 2], r"^noise_keys: expected 3 keys \(one per simulation\) or None, got \[1, 2\]$"),
    ([1, -1, None], r"^noise_keys\[1\]: expected a whole number >= 0 or None, got -1$"),
    ([1, True, None], r"^noise_keys\[1\]: expected a whole number >= 0 or None, got True$"),
])
def test_bad_noise_keys_are_one_line(keys, message):
    plant = Plant.from_params(ARM, options=NOISY)
    ctrl = make_controller("pd", None, ControllerModel.from_params(ARM), dt=plant.control_period)
    with pytest.raises(ConfigError, match=message):
        simulate(plant, [ctrl] * 3, GOAL, duration=0.01, q0=np.zeros(2), noise_keys=keys)
    with pytest.raises(ConfigError, match=r"^noise_keys\[0\]: expected a whole number >= 0 or None, got 1.5$"):
        simulate(plant, ctrl, GOAL, duration=0.01, q0=np.zeros(2), noise_keys=[1.5])


def test_a_sweeps_monte_carlo_draws_read_their_own_noise_each_as_its_single_run(tmp_path):
    """Two mismatch seeds of n_r = 0 (the same model): only the noise tells them apart, so their
    rows differ, and each is the metrics of the single run with its draw's key."""
    import csv
    from pathlib import Path

    from jointlab.experiments import models
    from jointlab.experiments.files import Mismatch
    from jointlab.studies.sweep import load_sweep, run_sweep

    experiment = Path(__file__).resolve().parents[1] / "experiments" / "regulation_mismatch.toml"
    (tmp_path / "noisy.toml").write_text(f"""
name = "noisy"
experiments = ["{experiment}"]
controllers = ["pd"]
duration = 0.2
tolerance = 1.0

[grid]
n_r = [0.0]
seeds = [1, 2]

[[plants]]
name = "noisy"
position_noise = 1e-3
""")
    sweep = load_sweep(tmp_path / "noisy.toml")
    run_sweep(sweep, tmp_path / "out", chunk_size=2, echo=lambda *a, **k: None)
    with open(tmp_path / "out" / "results.csv", newline="") as fh:
        rows = {int(r["seed"]): r for r in csv.DictReader(fh)}
    assert sorted(rows) == [1, 2] and rows[1]["rms_e1"] != rows[2]["rms_e1"]
    base = sweep.experiments[0]
    spec = next(c for c in base.controllers if c.label == "pd")
    for seed, row in rows.items():
        exp = dataclasses.replace(base, plant=sweep.plant_options[0][0], mismatch=Mismatch(0.0, seed, sweep.per_link))
        plant = models.plant(exp)
        ctrl = make_controller(spec.type, spec.gains, models.controller_model(exp), dt=plant.control_period)
        alone = run_metrics(simulate(plant, ctrl, exp.reference, duration=0.2, q0=np.array(exp.q0), noise_keys=[seed])[0])
        for name in ("max_error", "final_error", "effort"):
            np.testing.assert_allclose(float(row[name]), getattr(alone, name), rtol=1e-9, err_msg=f"seed {seed}: {name}")

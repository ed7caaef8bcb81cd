"""The linear sampled-data model of a row, its blocks against independent witnesses, and its
predicted boundaries against boundaries measured on MuJoCo."""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest

from jointlab.analysis import FEATURES, linear_loop, predict_boundary, rest_point, variant
from jointlab.analysis.linear import delay_system, law_jacobian, plant_continuous, sensor_system
from jointlab.analysis.table import FAST, ROWS, compute
from jointlab.arm.params import ArmParams
from jointlab.control import make_controller
from jointlab.errors import ConfigError
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.plant.mujoco_plant import Plant
from jointlab.plant.options import PlantOptions
from jointlab.plant.sensors import Sensors

UP = (math.pi / 2, -math.pi / 2)  # the report's regulation pose [rad]
PD = {"kp": 500.0, "kd": 100.0}
ELASTIC = PlantOptions(joint_stiffness=(1e5,), joint_damping=(12.6491,), integrator="RK4", substeps=2)  # the 2R's preset
J_ROTOR = 4.0**2 * 1e-2  # K_r²·J_m, joint side [kg·m²]


@pytest.fixture(scope="module")
def arm():
    return ArmParams()


@pytest.fixture(scope="module")
def model(arm):
    return ControllerModel.from_params(arm)


@pytest.fixture(scope="module")
def plant(arm):
    return Plant.from_params(arm)


@pytest.fixture(scope="module")
def elastic(arm):
    return Plant.from_params(arm, options=ELASTIC)


def build(name, gains, model, dt=1e-3):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return make_controller(name, gains, model, dt=dt)


# --- the blocks against witnesses ---------------------------------------------------------------
def test_plant_linearization_is_pinocchios_mass_matrix_and_gravity_jacobian(plant, model):
    q = np.array([1.2, -0.7])
    A, B = plant_continuous(plant, q)
    M = model.mass_matrix(q)  # Pinocchio, the controller's (here exact) model: a second witness
    h = 1e-6
    dg = np.column_stack([(model.gravity(q + h * e) - model.gravity(q - h * e)) / (2 * h) for e in np.eye(2)])
    Minv = np.linalg.inv(M)
    np.testing.assert_allclose(A[2:, :2], -Minv @ dg, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(A[2:, 2:], -Minv @ np.diag(model.drives.viscous_friction), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(B[2:], Minv @ np.diag(model.gear_ratios), rtol=1e-9)
    np.testing.assert_array_equal(A[:2], np.hstack([np.zeros((2, 2)), np.eye(2)]))


def test_plant_linearization_is_the_analytic_2r(arm, plant):
    # the report's appendix, corrected (jointlab.arm.analytic): a third witness, in closed form
    from jointlab.arm import analytic

    q = np.array([0.4, 1.1])
    A, B = plant_continuous(plant, q)
    M = analytic.mass_matrix(arm, q)
    c = analytic.coefficients(arm)
    s1, s12 = np.sin(q[0]), np.sin(q[0] + q[1])
    dg = np.array([[-c.a4 * s1 - c.a5 * s12, -c.a5 * s12], [-c.a5 * s12, -c.a5 * s12]])  # ∂g/∂q
    np.testing.assert_allclose(A[2:, :2], -np.linalg.solve(M, dg), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(B[2:], np.linalg.solve(M, np.diag(arm.gear_ratios)), rtol=1e-9)


def test_elastic_plant_has_the_rotor_as_its_own_degree_of_freedom(elastic):
    A, B = plant_continuous(elastic, np.zeros(elastic.model.nv))
    assert A.shape == (8, 8)
    rotor = elastic.rotor_adr
    nv = elastic.model.nv
    # the motor drives the rotor alone: K_r / (K_r² J_m) on its acceleration, nothing on the links
    np.testing.assert_allclose(B[nv + rotor, [0, 1]], 4.0 / J_ROTOR, rtol=1e-9)
    np.testing.assert_allclose(B[nv + elastic.link_adr], 0.0, atol=1e-6)  # the rotor body weighs 1e-9 kg
    # the spring on the rotor: −k / J_rotor on its own position
    np.testing.assert_allclose(A[nv + rotor[0], rotor[0]], -1e5 / J_ROTOR, rtol=1e-6)


def test_law_jacobians_are_the_gains(model):
    pd = build("pd", PD, model)
    J = law_jacobian(pd, np.array(UP), np.array(UP))
    np.testing.assert_allclose(J, -np.hstack([np.diag(pd.kp), np.diag(pd.kd)]) / 4.0, rtol=1e-7)
    pp = build("pp", None, model)
    K = np.asarray(pp.describe()["K"])  # on the motor-side state (K_r q, K_r q̇)
    np.testing.assert_allclose(law_jacobian(pp, np.zeros(2), np.zeros(2)), -K * 4.0, rtol=1e-7)


def test_pd_rests_where_its_proportional_torque_holds_gravity(plant, model):
    pd = build("pd", PD, model)
    rest = rest_point(pd, plant, UP)
    e = np.array(UP) - rest.q
    np.testing.assert_allclose(500.0 * e, model.gravity(rest.q), rtol=1e-8, atol=1e-8)  # K_p e = g(q)
    assert rest.offset > 0.05  # a visible gravity offset, the reason to linearize there
    fbl = build("fbl", None, model)
    assert rest_point(fbl, plant, UP).offset < 1e-9  # computed torque on the exact model: no offset
    pid = build("pid", {"kp": 1000.0, "ki": 1000.0, "kd": 200.0}, model)
    assert rest_point(pid, plant, UP).offset < 1e-12  # the integrator removes it


def test_elastic_rest_point_stretches_the_springs_by_the_gravity_torque(elastic, model):
    fbl = build("fbl", None, model)
    rest = rest_point(fbl, elastic, UP)
    deflection = rest.qpos[elastic.rotor_adr] - rest.qpos[elastic.link_adr]
    np.testing.assert_allclose(1e5 * deflection, model.gravity(rest.q), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(4.0 * rest.tau_m, 1e5 * deflection, rtol=1e-6)  # the motor holds the spring
    # the encoder (on the rotor) reads q_d but for fbl's model gravity taken at the rotor, not the link
    assert np.max(np.abs(rest.q_meas - np.array(UP))) < 1e-3 * np.max(np.abs(deflection))


def test_sensor_block_is_the_plants_velocity_filter():
    dt, n = 1e-3, 2
    opts = PlantOptions(velocity="difference", velocity_cutoff_hz=100.0)
    rng = np.random.default_rng(3)
    q = np.cumsum(rng.normal(0, 1e-3, (50, n)), axis=0)
    sensors = Sensors(opts, np.array([4.0, 4.0]), dt, 1)
    want = np.zeros((50, 2 * n))
    for k in range(50):
        sensors.measure(q[k][None], np.zeros((1, n)), want[k][None])
    S = sensor_system(opts, n, dt)
    A, B, C, D = (np.asarray(m) for m in (S.A, S.B, S.C, S.D))
    z = np.concatenate([q[0], np.zeros(n)])  # the filter starts with the first reading, speed 0
    got = np.zeros_like(want)
    for k in range(50):
        y = np.concatenate([q[k], np.zeros(n)])
        got[k] = C @ z + D @ y
        z = A @ z + B @ y
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


def test_delay_block_shifts_by_whole_periods():
    D = delay_system(3, 2, 1e-3)
    u = np.zeros((2, 8))
    u[0, 0], u[1, 2] = 1.0, 2.0
    y = control.forced_response(D, T=np.arange(8) * 1e-3, U=u).outputs
    np.testing.assert_allclose(y[0], np.roll(u[0], 3), atol=1e-15)
    np.testing.assert_allclose(y[1], np.roll(u[1], 3), atol=1e-15)


def test_linear_loop_follows_mujoco_from_a_small_start(plant, model):
    # pp_dr with d̂ on the measured q̈ at 63 Hz: its filter loop grows; model and MuJoCo agree step by step
    from jointlab.sim import simulate
    from jointlab.sim.references import Constant

    c = build("pp_dr", {"acceleration": "measured", "acceleration_cutoff_hz": 63.0}, model)
    loop = linear_loop(c, plant, q_d=(0.0, 0.0), margins=False)
    assert not loop.stable
    traj = simulate(plant, c, Constant((0.0, 0.0)), duration=0.2, q0=loop.rest.q + 1e-4, dq0=np.zeros(2))[0]
    A, C = np.asarray(loop.closed_loop.A), np.asarray(loop.closed_loop.C)
    x = np.zeros(A.shape[0])
    x[:2] = 1e-4  # the plant's position states come first; the filter starts at rest, as the law's
    for k in range(201):
        np.testing.assert_allclose(C[:2] @ x, traj.q[k] - loop.rest.q, atol=2e-7)
        x = A @ x


@pytest.mark.parametrize("delay", [37, 40, 41])  # [periods]: pd's edge is between 40 and 41
def test_measured_growth_per_period_is_the_spectral_radius(plant, model, delay):
    # the classifier's rate, from a MuJoCo run, against the model's dominant pole near the edge
    from jointlab.analysis.boundaries import run_row

    c, p = variant(build("pd", PD, model), plant, "delay_periods", delay)
    loop = linear_loop(c, p, q_d=UP, margins=False)
    _, verdict = run_row(c, p, q_d=UP, duration=3.0)
    assert verdict.stable == loop.stable
    assert math.log(verdict.growth_per_period) == pytest.approx(math.log(loop.spectral_radius), rel=0.1)


def test_margins_of_one_joint_agree_with_the_delay_boundary():
    arm1 = ArmParams.planar(1)
    p1, m1 = Plant.from_params(arm1), ControllerModel.from_params(arm1)
    pd = build("pd", PD, m1)
    loop = linear_loop(pd, p1, q_d=(0.3,))
    edge = predict_boundary(pd, p1, "delay_periods", q_d=(0.3,), lo=0, hi=400)
    # python-control's delay margin (phase / crossover) of the single loop, in periods: the first
    # unstable whole delay lies within one period of it
    assert edge.found and abs(edge.value - loop.margins.delay_periods[0]) <= 1.0
    assert loop.margins.gain[0] > 1.0 and loop.stable


def test_start_far_from_rest_leaves_the_linear_region(plant, model):
    pd = build("pd", PD, model)
    rest = rest_point(pd, plant, UP)
    near = linear_loop(pd, plant, q_d=UP, start=rest.q + 0.01, margins=False)
    far = linear_loop(pd, plant, q_d=UP, start=(0.0, 0.0), margins=False)
    assert near.start_linear and near.start_variation < 0.1
    assert not far.start_linear and far.start_variation > 0.1


# --- the elastic bound (docs/boundaries.md's worked example) ------------------------------------
def test_elastic_bound_is_sampled_data_not_elastic(elastic, model):
    pd = build("pd", PD, model)
    bound = 2.0 * J_ROTOR / (100.0 * 1e-3)  # k_d·dt/(K_r²J_m) < 2, as a factor on pd's gains
    edge = predict_boundary(pd, elastic, "gain_scale", q_d=UP, lo=1.0, hi=10.0, rel_tol=1e-2)
    assert edge.found and edge.value == pytest.approx(bound, rel=0.1)
    for scale in (1.0, 10.0, 100.0, 1000.0):  # continuous-time feedback on the rotor: stable for every gain
        c, _ = variant(pd, elastic, "gain_scale", scale)
        assert linear_loop(c, elastic, q_d=UP, margins=False).continuous_poles.real.max() < 0
    half = variant(pd, elastic, "control_period", 5e-4)
    edge_half = predict_boundary(half[0], half[1], "gain_scale", q_d=UP, lo=1.0, hi=20.0, rel_tol=1e-2)
    assert edge_half.value == pytest.approx(2.0 * edge.value, rel=0.1)  # the bound scales with 1/dt


def test_pp_is_unstable_on_the_elastic_2r_at_1ms_and_stable_at_half(elastic, model):
    for name in ("pp", "pp_dr"):
        at_1ms = linear_loop(build(name, None, model), elastic, q_d=UP, margins=False)
        c, p = variant(build(name, None, model), elastic, "control_period", 5e-4)
        at_half = linear_loop(c, p, q_d=UP, margins=False)
        assert not at_1ms.stable and at_half.stable
        assert at_1ms.continuous_poles.real.max() < 0


# --- bad input ----------------------------------------------------------------------------------
def test_bad_features_are_one_line_errors(plant, model):
    pd, pp = build("pd", PD, model), build("pp", None, model)
    with pytest.raises(ConfigError, match="unknown feature 'stiffness'; expected one of: delay_periods"):
        predict_boundary(pd, plant, "stiffness", q_d=UP)
    with pytest.raises(ConfigError, match="gain_scale: does not apply to pp"):
        predict_boundary(pp, plant, "gain_scale", q_d=UP)
    with pytest.raises(ConfigError, match="acceleration_cutoff_hz: does not apply to pd"):
        predict_boundary(pd, plant, "acceleration_cutoff_hz", q_d=UP)
    with pytest.raises(ConfigError, match='velocity_cutoff_hz: does not apply .*velocity = "difference"'):
        predict_boundary(pd, plant, "velocity_cutoff_hz", q_d=UP)
    with pytest.raises(ConfigError, match="joint_stiffness: does not apply to a rigid plant"):
        predict_boundary(pd, plant, "joint_stiffness", q_d=UP)
    with pytest.raises(ConfigError, match="delay_periods: expected lo < hi"):
        predict_boundary(pd, plant, "delay_periods", q_d=UP, lo=10, hi=5)
    with pytest.raises(ConfigError, match="q_d: expected 2 finite joint positions"):
        linear_loop(pd, plant, q_d=(0.0,))
    with pytest.raises(ConfigError, match="designed for a period of 0.001 s"):
        linear_loop(pd, plant, q_d=UP, options=PlantOptions(control_period=2e-3))


def test_no_boundary_in_range_is_a_marked_result(plant, model):
    pd = build("pd", PD, model)
    b = predict_boundary(pd, plant, "delay_periods", q_d=UP, lo=0, hi=10)
    assert not b.found and b.value is None and "no boundary in range" in b.note
    assert set(FEATURES) >= {"delay_periods", "control_period", "gain_scale", "joint_stiffness",
                             "velocity_cutoff_hz", "acceleration_cutoff_hz"}


# --- predicted against measured -----------------------------------------------------------------
def check_row(row):
    predicted, measured = compute(row)
    assert predicted.found and measured.found
    if FEATURES[row.feature].integer:
        assert measured.unstable_value - measured.stable_value == 1
    else:
        assert abs(measured.unstable_value / measured.stable_value - 1.0) <= 0.02 + 1e-12  # the 2 % bracket
    assert measured.contains(predicted.value, rel=0.10), (predicted, measured)


@pytest.mark.parametrize("row", ROWS[:FAST], ids=lambda r: f"{r.label}-{r.feature}")
def test_prediction_lies_within_10_percent_of_the_measured_bracket(row):
    check_row(row)


@pytest.mark.slow
@pytest.mark.parametrize("row", ROWS[FAST:], ids=lambda r: f"{r.label}-{r.feature}")
def test_prediction_table(row):
    check_row(row)

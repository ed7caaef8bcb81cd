"""Every registered controller: the interface, gain validation, and the closed-loop behaviour each
law promises on the real (MuJoCo) plant."""

from __future__ import annotations

import numpy as np
import pytest

from jointlab.control import design
from jointlab.control import REGISTRY, make_controller
from jointlab.errors import ConfigError
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.arm.params import ArmParams
from jointlab.sim.references import Constant, report_eq27
from jointlab.sim import simulate

Q_GOAL = np.array([np.pi / 2, -np.pi / 2])


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_controller_returns_finite_motor_torque_of_shape_n(name, model):
    ctrl = make_controller(name, None, model, dt=1e-3)
    tau_m = ctrl.compute(0.0, np.array([0.1, -0.2]), np.array([0.3, 0.4]), Q_GOAL, np.zeros(2), np.zeros(2))
    assert tau_m.shape == (2,)
    assert np.all(np.isfinite(tau_m))
    for key, arr in ctrl.internals.items():
        assert arr.shape == (2,), key


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_controller_refuses_unknown_gain(name, model):
    with pytest.raises(ConfigError, match=rf"{name}\.bogus: unknown gain"):
        make_controller(name, {"bogus": 1.0}, model, dt=1e-3)


def test_unknown_controller_lists_the_known_ones(model):
    with pytest.raises(ConfigError, match=r"unknown controller 'nope'; expected one of: .*fbl.*pp_sm"):
        make_controller("nope", None, model, dt=1e-3)


@pytest.mark.parametrize(
    "name, gains, match",
    [
        ("fbl", {"kp": -1.0}, r"fbl\.kp: expected values > 0"),
        ("fbl", {"kd": [1.0, 2.0, 3.0]}, r"fbl\.kd: expected a number or 2 numbers"),
        ("pd", {"kp": "high"}, r"pd\.kp: expected numbers"),
        ("pd", {"kd": float("nan")}, r"pd\.kd: expected finite numbers"),
        ("pid", {"integral_limit": 0.0}, r"pid\.integral_limit: expected values > 0"),
        ("pp", {"poles": [-1.0, -2.0]}, r"pp\.poles: expected 4 poles"),
        ("pp", {"poles": [-1.0, -2.0, 3.0, -4.0]}, r"pp.*(real part|non-negative|>= 0|positive|unstable)"),
        ("pp", {"poles": [-1.0, -2.0, "x", -4.0]}, r"pp\.poles\[2\]"),
        ("pp", {"design": "fuzzy"}, r"pp\.design: expected one of continuous, discrete"),
        ("pp_sm", {"phi": 0.0}, r"pp_sm\.phi: expected values > 0"),
        ("pp_sm", {"disturbance_rejection": "yes"}, r"pp_sm\.disturbance_rejection: expected true or false"),
        ("lqr", {"R": 0.0}, r"lqr.*R"),
        ("lqr", {"Q": [[1.0, 2.0], [3.0, 4.0]]}, r"lqr.*Q"),
        ("lqr", {"Q": -1.0}, r"lqr.*Q"),
    ],
)
def test_bad_gains_raise_config_error_naming_the_gain(name, gains, match, model):
    with pytest.raises(ConfigError, match=match):
        make_controller(name, gains, model, dt=1e-3)


def test_pp_closed_loop_poles_are_the_requested_ones(model):
    poles = [-13.0, -15.0, -11.0, -18.0]
    ctrl = make_controller("pp", {"poles": poles}, model, dt=1e-3)
    lin = ctrl.linear
    got = np.sort_complex(np.linalg.eigvals(lin.A - lin.B @ ctrl.K))
    np.testing.assert_allclose(got, np.sort_complex(np.array(poles, complex)), rtol=1e-8)


def test_pp_per_joint_gain_is_block_diagonal_and_coupled_option_exists(model):
    ctrl = make_controller("pp", None, model, dt=1e-3)
    K = ctrl.K
    assert K[0, 1] == 0 and K[0, 3] == 0 and K[1, 0] == 0 and K[1, 2] == 0
    coupled = make_controller("pp", {"structure": "coupled"}, model, dt=1e-3)
    lin = coupled.linear
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(lin.A - lin.B @ coupled.K)),
        np.sort_complex(np.array([-13.0, -15.0, -11.0, -18.0], complex)),
        rtol=1e-8,
    )


def test_lqr_gain_solves_the_riccati_equation(model):
    ctrl = make_controller("lqr", {"Q": [1e4, 1e4, 10.0, 10.0], "R": 2.0}, model, dt=1e-3)
    A, B, S = ctrl.linear.A, ctrl.linear.B, np.asarray(ctrl.design.S)
    Q, R = np.diag([1e4, 1e4, 10.0, 10.0]), 2.0 * np.eye(2)
    residual = A.T @ S + S @ A - S @ B @ np.linalg.solve(R, B.T @ S) + Q
    assert np.abs(residual).max() <= 1e-8 * np.abs(Q).max()
    np.testing.assert_allclose(ctrl.K, np.linalg.solve(R, B.T @ S), rtol=1e-9, atol=1e-12)


def test_continuous_design_too_fast_for_the_step_warns_naming_the_pole(model):
    with pytest.warns(design.SamplingWarning, match="-2000"):
        make_controller("pp", {"poles": [-2000.0, -15.0, -11.0, -18.0]}, model, dt=1e-3)


def test_discrete_design_places_the_mapped_poles_of_the_sampled_model(model):
    poles = np.array([-130.0, -150.0, -110.0, -180.0])
    ctrl = make_controller("pp", {"poles": list(poles), "design": "discrete"}, model, dt=1e-3)
    Ad, Bd = ctrl.linear.discretize(1e-3)
    z = np.sort_complex(np.linalg.eigvals(Ad - Bd @ ctrl.K))
    np.testing.assert_allclose(z, np.sort_complex(np.exp(poles * 1e-3).astype(complex)), rtol=1e-8)


def test_fbl_with_exact_model_makes_the_error_a_linear_second_order_system(plant, model):
    """ë + K_d ė + K_p e = 0: the measured error follows the closed-form critically damped decay."""
    kp, kd = 400.0, 40.0  # ω = 20 rad/s, ζ = 1
    ctrl = make_controller("fbl", {"kp": kp, "kd": kd}, model, dt=1e-3)
    tr = simulate(plant, ctrl, Constant(tuple(Q_GOAL)), duration=0.5, q0=np.zeros(2))[0]
    w = np.sqrt(kp)
    expected = Q_GOAL[None, :] * ((1 + w * tr.t) * np.exp(-w * tr.t))[:, None]
    # the torque is held over each 1 ms step: first-order in dt against ω = 20 rad/s
    assert np.abs(tr.e - expected).max() < 0.02 * np.abs(Q_GOAL).max()


def test_pd_gravity_compensation_removes_the_offset_that_pd_leaves(plant, model):
    ref = Constant(tuple(Q_GOAL))
    pd = simulate(plant, make_controller("pd", None, model, dt=1e-3), ref, duration=4.0, q0=np.zeros(2))[0]
    pdg = simulate(plant, make_controller("pd_g", None, model, dt=1e-3), ref, duration=4.0, q0=np.zeros(2))[0]
    assert np.abs(pd.e[-1]).min() > 1e-2
    assert np.abs(pdg.e[-1]).max() < 0.1 * np.abs(pd.e[-1]).min()


def test_pid_integral_removes_the_offset_given_time(plant, model):
    ref = Constant(tuple(Q_GOAL))
    tr = simulate(plant, make_controller("pid", {"kp": 1000.0, "ki": 1000.0, "kd": 200.0}, model, dt=1e-3), ref, duration=8.0, q0=np.zeros(2))[0]
    pd = simulate(plant, make_controller("pd", {"kp": 1000.0, "kd": 200.0}, model, dt=1e-3), ref, duration=8.0, q0=np.zeros(2))[0]
    assert np.abs(tr.e[-1]).max() < 0.05 * np.abs(pd.e[-1]).max()


def test_pp_dr_disturbance_estimate_is_the_gravity_at_rest(model):
    ctrl = make_controller("pp_dr", None, model, dt=1e-3)
    q = np.array([0.3, 0.7])
    ctrl.compute(0.0, q, np.zeros(2), q, np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(ctrl.internals["d"], model.gravity(q) / model.params.gear_ratios, rtol=1e-12)


def test_pp_sm_surface_and_saturation(model):
    ctrl = make_controller("pp_sm", {"gamma": 10.0, "ks": 50.0, "phi": 1.0, "disturbance_rejection": False}, model, dt=1e-3)
    base = make_controller("pp", None, model, dt=1e-3)
    q, dq = np.array([0.0, 0.0]), np.array([0.0, 0.0])
    qd_small, qd_big = np.array([0.01, -0.02]), np.array([1.0, -2.0])
    for qd in (qd_small, qd_big):
        u = ctrl.compute(0.0, q, dq, qd, np.zeros(2), np.zeros(2))
        s = 10.0 * qd
        np.testing.assert_allclose(ctrl.internals["s"], s, rtol=1e-12)
        robust = u - base.compute(0.0, q, dq, qd, np.zeros(2), np.zeros(2))
        np.testing.assert_allclose(robust, 50.0 * np.clip(s / 1.0, -1, 1), rtol=1e-12)


def test_decentralized_controllers_need_no_change_for_more_joints():
    arm = ArmParams.planar(4)
    model = ControllerModel.from_params(arm)
    poles = [-13.0, -15.0, -11.0, -18.0, -12.0, -14.0, -16.0, -17.0]
    for name, gains in [("pp", {"poles": poles}), ("pp_sm", {"poles": poles}), ("lqr", {"Q": 1e4, "R": 1.0}), ("fbl", None), ("pd", None)]:
        ctrl = make_controller(name, gains, model, dt=1e-3)
        u = ctrl.compute(0.0, np.zeros(4), np.zeros(4), np.ones(4), np.zeros(4), np.zeros(4))
        assert u.shape == (4,) and np.all(np.isfinite(u))


def textbook_torque(ctrl, tr) -> np.ndarray:
    """Each controller's law written out from its equations, row by row from the logged run
    (plain NumPy and the model's own methods): what the one (B, n) law must compute."""
    m, gear, n = ctrl.model, ctrl.gear, ctrl.n
    out = np.zeros_like(tr.u)
    integral = np.zeros(n)
    for k in range(tr.t.size):
        q, dq, qd, dqd, acc = tr.q[k], tr.dq[k], tr.qd[k], tr.dqd[k], tr.ddqd[k]
        e, de = qd - q, dqd - dq
        name = ctrl.name
        if name == "zero":
            u = np.zeros(n)
        elif name == "model_comp":
            u = m.nonlinear(q, dq) / gear
        elif name in ("pd", "pd_g"):
            u = (ctrl.kp * e + ctrl.kd * de + (m.gravity(q) if name == "pd_g" else 0.0)) / gear
        elif name == "pid":
            u = (ctrl.kp * e + ctrl.ki * integral + ctrl.kd * de) / gear
            integral = np.clip(integral + e * ctrl.dt, -ctrl.limit, ctrl.limit)
        elif name == "fbl":
            u = m.inverse_dynamics(q, dq, acc + ctrl.kd * de + ctrl.kp * e) / gear
        else:  # pp, pp_dr, pp_sm, lqr: eq. 17 on the motor-side state, + d̂ (eq. 20), + K_s sat(S/φ)
            x, xd = np.concatenate([gear * q, gear * dq]), np.concatenate([gear * qd, gear * dqd])
            u = ctrl.K @ (xd - x) if ctrl.scaling == "state" else ctrl.K_ref @ (gear * qd) - ctrl.K @ x
            u = u + ctrl.ff_acc * acc + ctrl.ff_vel * dqd
            d = (m.inverse_dynamics(q, dq, acc) - m.friction(dq) - ctrl.m_bar_total * acc) / gear if name != "pp" else 0.0
            if name == "pp_dr" or (name in ("pp_sm", "lqr") and ctrl.reject):
                u = u + d
            if name == "pp_sm":
                u = u + ctrl.ks * np.clip((ctrl.gamma * e + de) / ctrl.phi, -1.0, 1.0)
        out[k] = u
    return out


@pytest.mark.parametrize("name", sorted(REGISTRY))
@pytest.mark.parametrize("mismatch", [False, True])
def test_the_law_in_the_loop_is_the_controllers_equation(name, mismatch, plant, arm):
    """The torque the loop logged, row by row, against the law written out from its equation."""
    from jointlab.arm.params import perturb

    model = ControllerModel.from_params(perturb(arm, 0.5, 1) if mismatch else arm)
    ref = report_eq27()
    ctrl = make_controller(name, None, model, dt=1e-3)
    tr = simulate(plant, ctrl, ref, duration=1.0, q0=np.zeros(2))[0]
    tr.ddqd = ref.sample(tr.t).ddq
    expected = textbook_torque(ctrl, tr)
    scale = max(1.0, np.abs(expected).max())
    np.testing.assert_allclose(tr.u, expected, rtol=0, atol=1e-9 * scale)


def test_reference_scaling_kref_is_the_state_law_for_a_constant_target(plant, model):
    """Fig. 3's u = K_ref r − K x with unit DC gain equals eq. 17's K(x_d − x) when q̇_d = 0."""
    a = make_controller("pp", None, model, dt=1e-3)
    b = make_controller("pp", {"reference_scaling": "kref"}, model, dt=1e-3)
    n = 2
    np.testing.assert_allclose(b.K_ref, a.K[:, :n], rtol=1e-9, atol=1e-12)
    ref = Constant(tuple(Q_GOAL))
    ta = simulate(plant, a, ref, duration=0.5, q0=np.zeros(2))[0]
    tb = simulate(plant, b, ref, duration=0.5, q0=np.zeros(2))[0]
    np.testing.assert_allclose(tb.q, ta.q, atol=1e-9)


@pytest.mark.parametrize("name", ["pp", "pp_dr", "pp_sm", "lqr"])
def test_feedforward_in_the_loop_is_the_law_and_the_batch_is_the_single_run(name, plant, model):
    ref = report_eq27()
    ctrl = make_controller(name, {"feedforward": True}, model, dt=1e-3)
    single = simulate(plant, ctrl, ref, duration=0.5, q0=np.zeros(2))[0]
    # a batch of two on mujoco.batch (a list of one is the single run: one run takes mj_step)
    batch = simulate(plant, [make_controller(name, {"feedforward": True}, model, dt=1e-3), make_controller("pd", None, model, dt=1e-3)],
                     ref, duration=0.5, q0=np.zeros(2))
    single.ddqd = ref.sample(single.t).ddq
    expected = textbook_torque(ctrl, single)
    np.testing.assert_allclose(single.u, expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()))
    np.testing.assert_array_equal(batch.trajectory(0).u, single.u)


def test_feedforward_is_the_linear_models_torque_along_the_reference(model):
    ctrl = make_controller("pp", {"feedforward": True}, model, dt=1e-3)
    off = make_controller("pp", None, model, dt=1e-3)
    q, dq, qd, dqd, ddqd = np.zeros(2), np.zeros(2), np.zeros(2), np.array([1.0, -2.0]), np.array([3.0, 4.0])
    diff = ctrl.compute(0.0, q, dq, qd, dqd, ddqd) - off.compute(0.0, q, dq, qd, dqd, ddqd)
    lin = ctrl.linear
    gear = model.gear_ratios
    np.testing.assert_allclose(diff, lin.M_m @ (gear * ddqd) + lin.F_m @ (gear * dqd), rtol=1e-12)


def test_feedforward_cuts_the_tracking_error_of_pp_dr(plant, model):
    ref = report_eq27()
    plain = simulate(plant, make_controller("pp_dr", None, model, dt=1e-3), ref, duration=2.0, q0=np.zeros(2))[0]
    ff = simulate(plant, make_controller("pp_dr", {"feedforward": True}, model, dt=1e-3), ref, duration=2.0, q0=np.zeros(2))[0]
    rms = lambda tr: np.sqrt(np.mean(tr.e**2, axis=0))  # noqa: E731
    assert np.all(rms(ff) < 0.5 * rms(plain))


# --- pp_dr's acceleration: q̈_d (default) or eq. 12's measured q̈ ------------------------------------
MEASURED = {"acceleration": "measured", "acceleration_cutoff_hz": 10.0}


@pytest.mark.parametrize("gains, match", [
    ({"acceleration": "estimated"}, r"pp_dr\.acceleration: expected one of reference, measured"),
    ({"acceleration": "measured", "acceleration_cutoff_hz": 0.0}, r"pp_dr\.acceleration_cutoff_hz: expected a cutoff > 0"),
    ({"acceleration_cutoff_hz": float("inf")}, r"pp_dr\.acceleration_cutoff_hz"),
    ({"acceleration_cutoff_hz": True}, r"pp_dr\.acceleration_cutoff_hz"),
])
def test_pp_dr_acceleration_gains_are_checked(gains, match, model):
    with pytest.raises(ConfigError, match=match):
        make_controller("pp_dr", gains, model, dt=1e-3)


def test_pp_dr_default_is_the_reference_acceleration(model):
    ctrl = make_controller("pp_dr", None, model, dt=1e-3)
    assert ctrl.acceleration == "reference"
    assert ctrl.describe()["acceleration"] == "reference"


@pytest.mark.parametrize("name", ["pp_dr", "pp_sm", "lqr"])
def test_measured_acceleration_starts_at_zero_so_the_first_estimate_is_the_gravity_at_rest(name, model):
    extra = {"disturbance_rejection": True} if name == "lqr" else {}
    ctrl = make_controller(name, {**MEASURED, **extra}, model, dt=1e-3)
    q = np.array([0.3, 0.7])
    ctrl.compute(0.0, q, np.zeros(2), q, np.zeros(2), np.array([5.0, -3.0]))  # q̈_d is not read
    np.testing.assert_allclose(ctrl.internals["d"], model.gravity(q) / model.params.gear_ratios, rtol=1e-12)


@pytest.mark.parametrize("name", ["pp_dr", "pp_sm"])
def test_measured_acceleration_in_the_loop_is_the_filtered_backward_difference(name, plant, arm):
    """The logged torque against eq. 20 written out with â: the backward difference of the logged
    q̇ through the first-order low-pass, â_0 = 0."""
    from jointlab.arm.params import perturb

    model = ControllerModel.from_params(perturb(arm, 0.5, 1))
    ctrl = make_controller(name, MEASURED, model, dt=1e-3)
    ref = report_eq27()
    tr = simulate(plant, ctrl, ref, duration=1.0, q0=np.zeros(2))[0]
    assert tr.complete
    alpha = 1.0 - np.exp(-2.0 * np.pi * 10.0 * 1e-3)
    gear, n = ctrl.gear, ctrl.n
    acc, expected = np.zeros(n), np.zeros_like(tr.u)
    for k in range(tr.t.size):
        if k > 0:
            acc = acc + alpha * ((tr.dq[k] - tr.dq[k - 1]) / 1e-3 - acc)
        q, dq = tr.q[k], tr.dq[k]
        x, xd = np.concatenate([gear * q, gear * dq]), np.concatenate([gear * tr.qd[k], gear * tr.dqd[k]])
        d = (model.inverse_dynamics(q, dq, acc) - model.friction(dq) - ctrl.m_bar_total * acc) / gear
        u = ctrl.K @ (xd - x) + d
        if name == "pp_sm":
            u = u + ctrl.ks * np.clip((ctrl.gamma * (tr.qd[k] - q) + tr.dqd[k] - dq) / ctrl.phi, -1.0, 1.0)
        expected[k] = u
        np.testing.assert_allclose(tr.extras["d"][k], d, rtol=0, atol=1e-9 * max(1.0, np.abs(d).max()))
    np.testing.assert_allclose(tr.u, expected, rtol=0, atol=1e-9 * max(1.0, np.abs(expected).max()))


def test_measured_acceleration_brings_the_exact_model_onto_its_linear_design(plant, model):
    """Eq. 12 with the true q̈ and an exact model cancels the disturbance: the arm then moves as the
    linear model the poles were placed on (sampled at 1 ms). With q̈_d instead, ΔM(q)(q̈ − q̈_d) is
    left over; with q̈ measured only the filter's lag is, and less of it at a higher cutoff."""
    goal = np.array([1.2, -0.8])
    ref = Constant(tuple(goal))

    def deviation(gains):
        ctrl = make_controller("pp_dr", gains, model, dt=1e-3)
        tr = simulate(plant, ctrl, ref, duration=1.5, q0=np.zeros(2))[0]
        ad, bd = ctrl.linear.discretize(1e-3)
        xd = np.concatenate([goal * ctrl.gear, np.zeros(2)])
        x, q_lin = np.zeros(4), np.zeros_like(tr.q)
        for k in range(tr.t.size):
            q_lin[k] = x[:2] / ctrl.gear
            x = ad @ x + bd @ (ctrl.K @ (xd - x))
        return np.abs(tr.q - q_lin).max()

    reference, slow, fast = deviation(None), deviation(MEASURED), deviation({**MEASURED, "acceleration_cutoff_hz": 30.0})
    assert slow < 0.5 * reference
    assert fast < 0.6 * slow


def test_measured_acceleration_loop_is_stable_below_the_cutoff_its_eigenvalues_allow(plant, model):
    """â closes a loop through the arm's acceleration: each period scales it by 1 − α(1 − λ),
    λ = eig(M⁻¹(M̂ − M̄)), α = 1 − exp(−2π f_c dt). At the start pose q = 0 (the most negative λ on
    this arm) |1 − α(1 − λ)| < 1 bounds f_c; half that cutoff runs, 1.5x diverges within steps."""
    ctrl = make_controller("pp_dr", MEASURED, model, dt=1e-3)
    q0 = np.zeros(2)
    lam = np.linalg.eigvals(np.linalg.solve(model.mass_matrix(q0), model.mass_matrix(q0) - np.diag(ctrl.m_bar_total))).real
    alpha_max = 2.0 / (1.0 - lam.min())
    f_max = -np.log(1.0 - alpha_max) / (2.0 * np.pi * 1e-3)
    assert 50.0 < f_max < 80.0  # about 66 Hz on the report's arm
    ref = Constant(tuple(Q_GOAL))
    ok = simulate(plant, make_controller("pp_dr", {**MEASURED, "acceleration_cutoff_hz": 0.5 * f_max}, model, dt=1e-3),
                  ref, duration=1.0, q0=q0)[0]
    bad = simulate(plant, make_controller("pp_dr", {**MEASURED, "acceleration_cutoff_hz": 1.5 * f_max}, model, dt=1e-3),
                   ref, duration=1.0, q0=q0)[0]
    assert ok.complete and np.abs(ok.e[-1]).max() < 0.1
    assert not bad.complete and bad.t[-1] < 0.1


# --- what a setup holds: declared, named apart from the loop's own ------------------------------------
def _pd_variant(**attrs):
    """A subclass of PD with the class attributes (and methods) given."""
    from jointlab.control.pd import PD

    return type("Variant", (PD,), {"name": "variant", **attrs})


def _setup_with(extra):
    from jointlab.control.pd import PD

    def setup(self, ref):
        return {**PD.setup(self, ref), **extra}

    return setup


@pytest.mark.parametrize("attrs, message", [
    ({"setup_keys": ("G", "ff", "dt")}, r"^variant: setup key 'dt' is reserved \(LawParams' own attribute\); expected another name, none of: .*\blive\b"),
    ({"setup_keys": ("G", "ff", "tau")}, r"^variant: setup key 'tau' is reserved \(a column of the run's CSV\); expected another name"),
    ({"setup_keys": ("G", "ff", "1x")}, r"^variant: setup key '1x' is not a Python name; expected an identifier"),
    ({"setup_keys": ("G", "ff", "lambda")}, r"^variant: setup key 'lambda' is not a Python name"),
    ({"internal_names": ("q",)}, r"^variant: internal 'q' is reserved \(LawParams' own attribute\)"),
    ({"internal_names": ("e",)}, r"^variant: internal 'e' is reserved \(a column of the run's CSV\)"),
    ({"per_row": ("ff", "gain")}, r"^variant: per_row key 'gain' is not a setup key; expected one of: G, ff$"),
])
def test_a_reserved_or_invalid_name_is_refused_when_the_controller_is_built(attrs, message, model):
    with pytest.raises(ConfigError, match=message) as info:
        _pd_variant(**attrs)(make_controller("pd", None, model, dt=1e-3).gains, model, dt=1e-3)
    assert "\n" not in str(info.value)


def test_a_named_class_with_a_reserved_key_is_refused_where_the_file_names_it():
    from jointlab.control import check_controller_class

    with pytest.raises(ConfigError, match=r"^controllers\[1\]\.type: variant: setup key 'live' is reserved"):
        check_controller_class(_pd_variant(setup_keys=("G", "ff", "live")), where="controllers[1].type")


@pytest.mark.parametrize("attrs, message", [
    ({"setup": _setup_with({"gain": np.zeros(2)})},
     r"^variant: setup of simulation 0 returned keys \['G', 'ff', 'gain'\]; expected its setup_keys \['G', 'ff'\]$"),
    ({"setup_keys": None, "setup": _setup_with({"errors": np.zeros(2)})},
     r"^variant: setup key 'errors' is reserved \(LawParams' own attribute\)"),
    ({"setup_keys": None, "setup": _setup_with({"x": np.zeros(2)})}, r"^variant: setup key 'x' is reserved"),
    ({"prepare": staticmethod(lambda p: setattr(p, "dt", 0.5))},
     r"^variant: prepare rebound 'dt', LawParams' own attribute; expected a new name for what it derives$"),
])
def test_a_setup_or_prepare_that_would_overwrite_the_loops_own_names_is_refused(attrs, message, plant, model):
    cls = _pd_variant(**attrs)
    ctrl = cls(make_controller("pd", None, model, dt=1e-3).gains, model, dt=1e-3)
    with pytest.raises(ConfigError, match=message):
        simulate(plant, ctrl, Constant(Q_GOAL), duration=0.01, q0=np.zeros(2))[0]


def test_undeclared_setup_keys_that_are_valid_names_run(plant, model):
    """A user's class that does not declare setup_keys runs with the keys its setup returns."""
    cls = _pd_variant(setup_keys=None, setup=_setup_with({"gain": np.ones(2)}))
    ctrl = cls(make_controller("pd", None, model, dt=1e-3).gains, model, dt=1e-3)
    mine = simulate(plant, ctrl, Constant(Q_GOAL), duration=0.05, q0=np.zeros(2))[0]
    theirs = simulate(plant, make_controller("pd", None, model, dt=1e-3), Constant(Q_GOAL), duration=0.05, q0=np.zeros(2))[0]
    np.testing.assert_array_equal(mine.u, theirs.u)


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_builtin_declares_exactly_what_its_setup_returns(name, model):
    from jointlab.control.base import RESERVED_NAMES

    ctrl = make_controller(name, None, model, dt=1e-3)
    ref = Constant(Q_GOAL).sample(np.arange(3) * 1e-3)
    keys = set(ctrl.setup(ref))
    assert ctrl.setup_keys is not None and keys == set(ctrl.setup_keys)
    assert not keys & RESERVED_NAMES and not set(ctrl.internal_names) & RESERVED_NAMES


# --- PID's anti-windup sees the drive's saturation, in a batch whose PID runs are scattered ----------------
def test_pid_anti_windup_holds_the_integral_while_saturated_in_a_scattered_batch(arm, model):
    """pid, pd, pid on a torque-limited plant: each PID member is its single run bit for bit, and
    its integral (recovered from the command: u_cmd = PD part + K_i/K_r ∫e) is held on every row
    after a saturated one where e has the command's sign, and advanced by e·dt on the others."""
    from jointlab.plant.mujoco_plant import Plant
    from jointlab.plant.options import PlantOptions

    limited = Plant.from_params(arm, options=PlantOptions(torque_limit=60.0))
    gains = {"kp": 500.0, "ki": 800.0, "kd": 100.0}
    pids = [make_controller("pid", gains, model, dt=1e-3) for _ in range(2)]
    pd = make_controller("pd", {"kp": 500.0, "kd": 100.0}, model, dt=1e-3)
    ref, args = Constant(Q_GOAL), dict(duration=0.6, q0=np.zeros(2))
    batch = simulate(limited, [pids[0], pd, pids[1]], ref, **args)
    alone = simulate(Plant.from_params(arm, options=PlantOptions(torque_limit=60.0)), pids[0], ref, **args)[0]
    assert alone.saturated[:, 0].any() and not alone.saturated[:, 0].all()
    for i in (0, 2):
        member = batch.trajectory(i)
        for name in ("q", "dq", "u", "u_cmd", "saturated"):
            np.testing.assert_array_equal(getattr(member, name), getattr(alone, name), err_msg=f"member {i}: {name}")
    ki_m, dt = 800.0 / model.gear_ratios, 1e-3
    zero = np.zeros(2)
    pd_part = np.array([pd.compute(alone.t[k], alone.q[k], alone.dq[k], alone.qd[k], alone.dqd[k], zero)
                        for k in range(alone.t.size)])
    integral = (alone.u_cmd - pd_part) / ki_m  # ∫e dt used at each row [rad·s]
    step = np.diff(integral, axis=0)  # row k -> k+1
    inc = alone.qd[1:-1] * dt - alone.q[1:-1] * dt  # e·dt of rows 1..N-2
    held = alone.saturated[:-2] & (inc * alone.u_cmd[1:-1] > 0)  # saturated on the row before, e pushing further out
    assert held.sum() > 10 and (~held).sum() > 10
    np.testing.assert_allclose(step[1:][held], 0.0, atol=1e-9)
    np.testing.assert_allclose(step[1:][~held], inc[~held], rtol=1e-6, atol=1e-9)

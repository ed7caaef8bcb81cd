"""The step-response figures, each defined once in jointlab.sim.metrics: behaviour on known responses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jointlab.sim.metrics import SETTLING_BAND, overshoot, rise_time, run_metrics, settling_time

DT = 1e-3


def second_order_step(zeta: float, wn: float, t: np.ndarray) -> np.ndarray:
    """Unit step response of wn²/(s² + 2ζwn s + wn²), 0 < ζ < 1."""
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    return 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)


@pytest.mark.parametrize("tau", [0.01, 0.05, 0.3])
def test_first_order_decay_settles_into_a_2_percent_band_at_tau_ln_50(tau):
    t = np.arange(0, 10 * tau, DT)
    e = np.exp(-t / tau)
    ts = settling_time(t, e, 0.02)
    assert tau * math.log(50) <= ts < tau * math.log(50) + DT


def test_an_error_that_leaves_the_band_again_starts_the_stay_afresh():
    t = np.arange(0, 1, DT)
    e = np.exp(-t / 0.02)
    first = settling_time(t, e, 0.02)
    e[(t >= 0.5) & (t < 0.6)] = 0.05  # a disturbance pushes it out for 100 ms
    assert settling_time(t, e, 0.02) == pytest.approx(0.6, abs=DT / 2)
    assert first < 0.1


def test_never_settling_gives_nan_and_never_leaving_gives_the_first_sample():
    t = np.arange(0.2, 1, DT)
    assert math.isnan(settling_time(t, np.full(t.size, 0.5), 0.1))
    assert math.isnan(settling_time(t, np.where(t < t[-1], 0.0, 1.0), 0.1))  # out on the last sample
    assert settling_time(t, np.zeros(t.size), 0.1) == t[0]  # on t's axis, not since the start
    assert math.isnan(settling_time(np.zeros(0), np.zeros((0, 2)), 0.1))


def test_a_sample_that_is_not_finite_is_outside_the_band():
    t = np.arange(0, 1, DT)
    e = np.zeros(t.size)
    e[-1] = np.nan
    assert math.isnan(settling_time(t, e, 0.1))
    assert math.isnan(overshoot(e[:, None] - 1.0)[0])


def test_every_joint_must_be_within_its_band_and_bands_may_differ_per_joint():
    t = np.arange(0, 1, DT)
    fast, slow = np.exp(-t / 0.01), np.exp(-t / 0.1)
    e = np.column_stack([fast, slow])
    assert settling_time(t, e, 0.02) == settling_time(t, slow, 0.02)
    # with a wide band on the slow joint, the fast one decides
    assert settling_time(t, e, np.array([0.02, 1.0])) == settling_time(t, fast, 0.02)


def test_the_run_metrics_use_the_same_definition(plant, model):
    from jointlab.control import make_controller
    from jointlab.sim import simulate
    from jointlab.sim.references import Constant

    ctrl = make_controller("fbl", {"kp": 400.0, "kd": 40.0}, model, dt=plant.control_period)
    traj = simulate(plant, ctrl, Constant((0.5, -0.5)), duration=1.0, q0=np.zeros(2))[0]
    assert run_metrics(traj).settling_time == settling_time(traj.t, traj.e, SETTLING_BAND)
    assert 0 < run_metrics(traj).settling_time < 1.0


@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.5, 0.7])
def test_overshoot_of_a_second_order_step_response_matches_the_closed_form(zeta):
    wn, step = 20.0, -0.8  # a step downwards: the direction comes from the error's first row
    t = np.arange(0, 3, DT)
    q = step * second_order_step(zeta, wn, t)
    e = (step - q)[:, None]  # target − response
    expected = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    # the peak is sampled: off by at most the curvature over half a sample, (wn·dt)² relative
    np.testing.assert_allclose(overshoot(e)[0] / abs(step), expected, rtol=(wn * DT) ** 2)
    np.testing.assert_allclose(overshoot(e, np.array([step]))[0], overshoot(e)[0], rtol=0)


def test_overshoot_is_zero_without_a_crossing_and_per_joint():
    t = np.arange(0, 1, DT)
    over = 1 - second_order_step(0.3, 20.0, t)  # crosses zero: overshoot
    mono = np.exp(-t / 0.05)  # never crosses
    still = np.zeros(t.size)  # starts on target: no direction, no overshoot
    out = overshoot(np.column_stack([over, mono, still]))
    assert out.shape == (3,) and out[0] > 0.3 and out[1] == 0.0 and out[2] == 0.0
    assert not np.signbit(out).any()


def test_rise_time_of_a_first_order_decay_is_tau_ln_10_to_90_percent():
    tau = 0.05
    t = np.arange(0, 1, DT)
    e = np.column_stack([np.exp(-t / tau), 0.5 * np.exp(-t / tau)])
    # the limit is 10 % of the largest initial error, so the larger joint decides
    assert tau * math.log(10) <= rise_time(t, e, 0.9) < tau * math.log(10) + DT
    assert math.isnan(rise_time(t, np.ones(t.size), 0.9))
    with pytest.raises(ValueError, match=r"rise_time: expected a fraction in \(0, 1\], got 1.5"):
        rise_time(t, e, 1.5)


def test_mismatched_rows_are_refused():
    with pytest.raises(ValueError, match=r"settling_time: expected t \(rows,\) and error"):
        settling_time(np.arange(3.0), np.zeros((4, 2)), 0.1)

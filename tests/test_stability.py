"""The run classifier: decaying, sustained, growing and diverging envelopes, synthetic and real."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jointlab.analysis import stability
from jointlab.errors import ConfigError

DT = 1e-3
T = np.arange(0.0, 3.0 + DT / 2, DT)


def signals(amp: np.ndarray, w: float = 20.0, offset: float = 0.0):
    """(e, dq) of a 1-joint oscillation e = offset + amp(t) cos(w t), dq = −ė."""
    e = offset + amp * np.cos(w * T)
    dq = -np.gradient(e, DT)
    return e[:, None], dq[:, None]


def test_decaying_oscillation_is_stable_with_its_rate():
    e, dq = signals(0.1 * np.exp(-2.0 * T), offset=0.1)  # pd-like: decays about a gravity offset
    v = stability(T, e, dq, dt=DT)
    assert v.stable and v.kind == "decaying"
    assert v.rate == pytest.approx(-2.0, abs=0.2)  # [1/s]
    assert v.rate_per_period == pytest.approx(v.rate * DT)
    assert v.growth_per_period == pytest.approx(math.exp(-2.0 * DT), abs=2e-4)


def test_overdamped_decay_is_stable():
    e = (0.2 * np.exp(-3.0 * T))[:, None]
    v = stability(T, e, (0.6 * np.exp(-3.0 * T))[:, None], dt=DT)
    assert v.stable and v.rate == pytest.approx(-3.0, abs=0.3)


def test_growing_oscillation_is_not_stable():
    e, dq = signals(1e-3 * np.exp(0.5 * T))
    v = stability(T, e, dq, dt=DT)
    assert not v.stable and v.kind == "growing"
    assert v.rate == pytest.approx(0.5, abs=0.1)


@pytest.mark.parametrize("w", [10.0, 20.0, 300.0])  # [rad/s]: at least two periods in the window
def test_sustained_oscillation_is_not_stable(w):
    # bounded and complete, like pd's runs just past an edge: a limit cycle is not stability
    e, dq = signals(np.full_like(T, 0.05), w=w, offset=0.1)
    v = stability(T, e, dq, dt=DT)
    assert not v.stable and v.kind == "sustained"
    assert abs(v.rate) < 0.1


def test_slow_decay_below_min_decay_is_not_stable():
    # 2 % lost over the window: neither at rest nor decaying by the 10 % the verdict asks for
    e, dq = signals(0.05 * np.exp(-0.013 * T))
    assert stability(T, e, dq, dt=DT).kind == "sustained"
    assert stability(T, e, dq, dt=DT, min_decay=0.01).stable


def test_noise_below_the_floors_is_rest_and_above_is_not():
    rng = np.random.default_rng(0)
    small = rng.normal(0.0, 1e-8, (T.size, 2))
    v = stability(T, 0.1 + small, small, dt=DT)
    assert v.stable and v.kind == "settled"
    big = rng.normal(0.0, 1e-3, (T.size, 2))
    assert not stability(T, 0.1 + big, big, dt=DT).stable  # persistent fluctuation: not at rest
    fading = big * np.exp(-1.5 * T)[:, None]  # ends at 1e-5 rad, above the floors
    assert stability(T, 0.1 + fading, fading, dt=DT).kind == "decaying"


def test_a_run_that_ends_faster_than_it_started_has_grown():
    amp = np.where(T < 1.0, 1e-3 * np.exp(5.0 * T), 1e-3 * math.exp(5.0) * np.exp(-0.5 * (T - 1.0)))
    e, dq = signals(amp)
    v = stability(T, e, dq, dt=DT, transient=0.5)
    assert not v.stable and v.kind == "growing"


def test_incomplete_or_nonfinite_runs_diverged():
    e, dq = signals(np.exp(3.0 * T))
    v = stability(T[:2000], e[:2000], dq[:2000], dt=DT, complete=False)
    assert not v.stable and v.kind == "diverged"
    assert v.rate > 0
    dq = dq.copy()
    dq[2500:] = np.nan
    assert stability(T, e, dq, dt=DT).kind == "diverged"


def test_tracking_speed_is_judged_against_the_reference_speed():
    dqd = np.cos(T)[:, None]
    e = (1e-3 * np.exp(-2.0 * T))[:, None]
    assert stability(T, e, dqd + 2e-3 * np.exp(-2.0 * T)[:, None], dt=DT, dqd=dqd).stable
    assert not stability(T, e, dqd, dt=DT).stable  # without dqd the tracking motion itself looks sustained


@pytest.mark.parametrize("kwargs, match", [
    (dict(dt=0.0), "dt"),
    (dict(dt=DT, transient=1.0), "transient"),
    (dict(dt=DT, min_decay=0.0), "min_decay"),
])
def test_bad_arguments_name_the_field(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        stability(T, T[:, None], T[:, None], **kwargs)


def test_shapes_are_checked():
    with pytest.raises(ConfigError, match="N rows"):
        stability(T, T[:-1, None], T[:, None], dt=DT)
    with pytest.raises(ConfigError, match="numeric arrays"):
        stability(T, ["a"] * T.size, T, dt=DT)
    with pytest.raises(ConfigError, match="dqd: expected the shape of dq"):
        stability(T, T, T, dt=DT, dqd=T[:10])


# --- real short runs on MuJoCo ------------------------------------------------------------------
@pytest.fixture(scope="module")
def row():
    from jointlab.arm.params import ArmParams
    from jointlab.control import make_controller
    from jointlab.model.pinocchio_model import ControllerModel
    from jointlab.plant.mujoco_plant import Plant

    arm = ArmParams()
    model = ControllerModel.from_params(arm)
    return arm, Plant.from_params(arm), make_controller("pd", {"kp": 500.0, "kd": 100.0}, model, dt=1e-3)


Q_D = (math.pi / 2, -math.pi / 2)


def test_real_run_within_the_delay_edge_is_stable(row):
    from jointlab.analysis.boundaries import run_row, variant

    _, plant, pd = row
    c, p = variant(pd, plant, "delay_periods", 10)
    traj, v = run_row(c, p, q_d=Q_D, duration=3.0)
    assert traj.complete and v.stable and v.rate < 0


def test_a_tracking_run_is_judged_on_its_speed_error(row):
    # the report's tracking task (eq. 27) with fbl: stable, although the arm never stops; its
    # sampled law leaves a forced tracking error (0.1 mrad here), rest once the floors allow it
    from jointlab.analysis import stability_of
    from jointlab.control import make_controller
    from jointlab.sim import simulate
    from jointlab.sim.references import report_eq27

    arm, plant, pd = row
    fbl = make_controller("fbl", None, pd.model, dt=1e-3)
    traj = simulate(plant, fbl, report_eq27(), duration=3.0, q0=np.zeros(2))[0]
    assert stability_of(traj, error_floor=1e-3, speed_floor=0.05).kind == "settled"
    # its speed alone, the reference's motion, is not rest at any such floor
    assert not stability(traj.t, traj.e, traj.dq, dt=DT, error_floor=1e-3, speed_floor=0.05).stable


def test_real_run_past_the_delay_edge_is_complete_but_not_stable(row):
    # the case: bounded, complete = true, and yet not stable
    from jointlab.analysis.boundaries import run_row, variant

    _, plant, pd = row
    c, p = variant(pd, plant, "delay_periods", 42)  # one period past the edge (41, predicted and measured)
    traj, v = run_row(c, p, q_d=Q_D, duration=8.0)
    assert traj.complete
    assert not v.stable and v.kind in ("sustained", "growing")

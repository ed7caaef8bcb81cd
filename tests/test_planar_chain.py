"""The generic planar chain, ArmParams.planar(n) through arm_mjcf / arm_urdf, for n = 1..20:
MuJoCo and Pinocchio agree, and every registered controller runs on n = 7 unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from jointlab.control import REGISTRY, make_controller
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.arm.params import ArmParams
from jointlab.plant.mujoco_plant import Plant
from jointlab.sim.references import Sinusoid
from jointlab.sim import simulate

RTOL = 1e-9


@pytest.mark.parametrize("n", range(1, 21))
def test_engines_agree_on_the_planar_chain(n: int) -> None:
    params = ArmParams.planar(n)
    plant, model = Plant.from_params(params), ControllerModel.from_params(params)
    assert plant.n == model.n == n
    rng = np.random.default_rng(n)
    for _ in range(3):
        q, dq = rng.uniform(-np.pi, np.pi, n), rng.uniform(-2.0, 2.0, n)
        plant.set_state(q, dq)
        m_mj, m_pin = plant.mass_matrix(), model.mass_matrix(q)
        b_mj, b_pin = plant.bias(), model.nonlinear(q, dq) - model.friction(dq)
        np.testing.assert_allclose(m_pin, m_mj, rtol=0, atol=RTOL * max(1.0, np.abs(m_mj).max()))
        np.testing.assert_allclose(b_pin, b_mj, rtol=0, atol=RTOL * max(1.0, np.abs(b_mj).max()))
        assert np.abs(b_mj).max() > 1.0  # gravity loads every random pose: the check can fail


@pytest.mark.parametrize("name", sorted(REGISTRY))
def test_every_controller_runs_on_seven_links(name: str) -> None:
    # K_r = 100: with the report's K_r = 4 a 7 m chain's coupling swamps the decentralized model
    # (joint 1's mean inertia is ~1100 kg m^2 against ~3 at the tip) and pole placement on the
    # mean diagonal diverges within 20 ms -- physics, not code; the report's "higher K_r
    # linearizes" is what makes the decentralized laws hold here.
    n = 7
    params = ArmParams.planar(n, gear_ratios=(100.0,) * n)
    plant, model = Plant.from_params(params), ControllerModel.from_params(params)
    gains = {"pp": {"poles": [-10.0, -12.0] * n}, "pp_dr": {"poles": [-10.0, -12.0] * n},
             "pp_sm": {"poles": [-10.0, -12.0] * n}}.get(name)
    ctrl = make_controller(name, gains, model, dt=plant.control_period)
    q0 = np.full(n, 0.1)
    ref = Sinusoid(offset=tuple(q0), amplitude=(0.05,) * n, omega=(3.0,) * n, phase=(0.0,) * n)
    traj = simulate(plant, ctrl, ref, duration=0.05, q0=q0, dq0=np.zeros(n))[0]
    assert traj.complete, traj.failure
    assert traj.q.shape == (51, n) and np.isfinite(traj.u).all()

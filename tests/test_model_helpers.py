"""The model helpers a law calls on (B, n) arrays, against MuJoCo (the plant built from the same
parameters) and against Pinocchio's own algorithms: M̂ v, Ĉ(q, q̇) v (by the polarization of the
bias, and Ṁ̂ = Ĉ + Ĉᵀ), ĝ, F̂_v v, inverse dynamics, τ_m = τ / K_r; each simulation of a batch with
its own model."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from numpy.testing import assert_allclose

from jointlab.arm.mjcf import arm_mjcf
from jointlab.arm.params import ArmParams
from jointlab.control.base import LawParams
from jointlab.control.model_helpers import (
    coriolis_times, gravity, inverse_dynamics, mass_times, to_motor, viscous_friction,
)
from jointlab.model.pinocchio_model import ControllerModel

TOL = 1e-10  # relative to the largest entry: the two engines agree to ~1e-14 (stack notes)

ARMS = [
    ArmParams(),
    ArmParams.planar(3, masses=(9.0, 6.0, 3.0), lengths=(0.9, 0.7, 0.5), com_offsets=(0.4, 0.3, 0.2),
                     gear_ratios=(50.0, 30.0, 10.0), viscous_friction=(2.0, 1.0, 0.5)),
    ArmParams.planar(3, masses=(5.0, 4.0, 2.0), lengths=(1.0, 0.6, 0.4), com_offsets=(0.5, 0.25, 0.2),
                     gear_ratios=(20.0, 15.0, 8.0), viscous_friction=(4.0, 3.0, 1.5)),
]


def _batch(params: list[ArmParams]) -> LawParams:
    models = [ControllerModel.from_params(a) for a in params]
    return LawParams(size=len(models), n=models[0].n, dt=1e-3, models=models)


@pytest.fixture(scope="module")
def batch3() -> tuple[LawParams, list[tuple[mujoco.MjModel, mujoco.MjData]]]:
    """Two different 3R arms in one batch, with their MuJoCo plants."""
    arms = ARMS[1:]
    engines = []
    for a in arms:
        m = mujoco.MjModel.from_xml_string(arm_mjcf(a))
        engines.append((m, mujoco.MjData(m)))
    return _batch(arms), engines


def _states(n: int, b: int, seed: int):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-np.pi, np.pi, (b, n)), rng.uniform(-3, 3, (b, n)), rng.uniform(-3, 3, (b, n)),
            rng.uniform(-50, 50, (b, n)))


def _mujoco(engine, q, dq):
    m, d = engine
    d.qpos[:], d.qvel[:] = q, dq
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return full, d.qfrc_bias.copy()


@pytest.mark.parametrize("seed", range(3))
def test_mass_gravity_and_bias_match_mujoco(batch3, seed):
    p, engines = batch3
    q, dq, v, _ = _states(p.n, p.size, seed)
    mv, g, cq = (np.zeros((p.size, p.n)) for _ in range(3))
    mass_times(p, q, v, mv)
    gravity(p, q, g)
    coriolis_times(p, q, dq, dq, cq)
    for i, engine in enumerate(engines):
        full, bias = _mujoco(engine, q[i], dq[i])
        _, g_mj = _mujoco(engine, q[i], np.zeros(p.n))
        assert_allclose(mv[i], full @ v[i], rtol=0, atol=TOL * np.abs(full @ v[i]).max())
        assert_allclose(g[i], g_mj, rtol=0, atol=TOL * np.abs(g_mj).max())
        assert_allclose(cq[i], bias - g_mj, rtol=0, atol=TOL * max(1.0, np.abs(bias).max()))


@pytest.mark.parametrize("seed", range(3))
def test_coriolis_times_any_vector_is_the_polarized_bias(batch3, seed):
    """Ĉ(q, a) b = ½ [h(a + b) − h(a) − h(b)] with h(v) = rnea(q, v, 0) − ĝ(q) = Ĉ(q, v) v: the
    Christoffel form is symmetric in its two velocity slots. h from MuJoCo's bias, the witness."""
    p, engines = batch3
    q, a, b, _ = _states(p.n, p.size, seed)
    out = np.zeros((p.size, p.n))
    coriolis_times(p, q, a, b, out)
    for i, engine in enumerate(engines):
        _, g = _mujoco(engine, q[i], np.zeros(p.n))
        h = lambda v: _mujoco(engine, q[i], v)[1] - g  # noqa: E731
        want = 0.5 * (h(a[i] + b[i]) - h(a[i]) - h(b[i]))
        assert_allclose(out[i], want, rtol=0, atol=1e-9 * np.abs(h(a[i] + b[i])).max())


def test_mass_derivative_is_c_plus_c_transposed(batch3):
    """Ṁ̂ = Ĉ + Ĉᵀ along q̇ (central difference of M̂ at h = 1e-6 s; tolerance 1e-6 of the largest entry)."""
    p, _ = batch3
    q, dq, _, _ = _states(p.n, p.size, 11)
    eye = np.eye(p.n)
    C, Mp, Mm = (np.zeros((p.size, p.n, p.n)) for _ in range(3))
    col = np.zeros((p.size, p.n))
    h = 1e-6
    for j in range(p.n):
        unit = np.broadcast_to(eye[j], (p.size, p.n)).copy()
        coriolis_times(p, q, dq, unit, col)
        C[:, :, j] = col
        mass_times(p, q + h * dq, unit, col)
        Mp[:, :, j] = col
        mass_times(p, q - h * dq, unit, col)
        Mm[:, :, j] = col
    mdot = (Mp - Mm) / (2 * h)
    assert_allclose(C + np.swapaxes(C, 1, 2), mdot, rtol=0, atol=1e-6 * np.abs(mdot).max())


def test_inverse_dynamics_is_mujocos_and_friction_is_each_models(batch3):
    p, engines = batch3
    q, dq, _, ddq = _states(p.n, p.size, 5)
    tau, bare, fr = (np.zeros((p.size, p.n)) for _ in range(3))
    inverse_dynamics(p, q, dq, ddq, tau)
    inverse_dynamics(p, q, dq, ddq, bare, friction=False)
    viscous_friction(p, dq, fr)
    for i, (m, d) in enumerate(engines):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[i], dq[i], ddq[i]
        mujoco.mj_inverse(m, d)
        assert_allclose(tau[i], d.qfrc_inverse, rtol=0, atol=TOL * np.abs(d.qfrc_inverse).max())
        assert_allclose(fr[i], np.asarray(p.models[i].drives.viscous_friction) * dq[i], rtol=1e-15)
        assert_allclose(bare[i], pin.rnea(p.models[i].model, p.models[i].data, q[i], dq[i], ddq[i]), rtol=1e-15)
    assert not np.allclose(fr[0] / dq[0], fr[1] / dq[1]), "each simulation its own friction"


def test_row_views_and_arrays_agree_and_to_motor_divides_by_the_gear(batch3):
    p, _ = batch3
    q, dq, v, _ = _states(p.n, p.size, 2)
    a, b = np.zeros((p.size, p.n)), np.zeros((p.size, p.n))
    coriolis_times(p, q, dq, v, a)
    coriolis_times(p, p.rows(q), p.rows(dq), p.rows(v), b)
    np.testing.assert_array_equal(a, b)
    tau_m = np.zeros_like(a)
    to_motor(p, a, tau_m)
    gears = np.array([m.gear_ratios for m in p.models])
    assert_allclose(tau_m * gears, a, rtol=1e-15)


def test_a_stopped_simulation_is_skipped():
    p = _batch([ARMS[0], ARMS[0]])
    p.set_live(np.array([True, False]))
    out = np.full((2, 2), 7.0)
    gravity(p, np.zeros((2, 2)), out)
    assert np.all(out[1] == 7.0) and np.all(out[0] != 7.0)

"""The elastic drives' fastest mode (plant.safety.spring_modes): the coupled eigenproblem against a
free vibration of the plant itself, and against the scalar two-mass formula it replaces."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest
from scipy.linalg import eigh

from jointlab.arm.params import ArmParams
from jointlab.plant.mujoco_plant import Plant
from jointlab.plant.options import PlantOptions
from jointlab.plant.safety import spring_modes, spring_stiffness

K_SPRING = 1e5  # [N·m/rad], the 2R's realistic preset


def _plant(damping: float = 0.0) -> Plant:
    return Plant.from_params(ArmParams(), options=PlantOptions(joint_stiffness=(K_SPRING,), joint_damping=(damping,)))


def _free_vibration_frequency(plant: Plant, q: np.ndarray) -> tuple[float, float]:
    """(predicted ω, measured ω) [rad/s]: the plant released from a small stretch along its fastest
    mode, without gravity or damping, stepped at 1 µs; ω from the zero crossings of the mode's
    coordinate."""
    m = copy.copy(plant.model)
    m.opt.gravity[:] = 0.0
    m.dof_damping[:] = 0.0
    m.opt.timestep = 1e-6
    d = mujoco.MjData(m)
    qpos, _ = plant.full_state(q, None)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    w2, vec = eigh(spring_stiffness(plant), M)
    v = vec[:, int(np.argmax(w2))]
    d.qpos[:] = qpos + 1e-5 * v / np.abs(v).max()
    coord = np.empty(20000)
    for i in range(coord.size):
        mujoco.mj_step(m, d)
        coord[i] = v @ M @ (d.qpos - qpos)
    crossings = np.flatnonzero(np.sign(coord[1:]) != np.sign(coord[:-1]))
    period = 2 * (crossings[-1] - crossings[0]) / (len(crossings) - 1) * m.opt.timestep
    return float(np.sqrt(w2.max())), 2 * np.pi / period


@pytest.mark.parametrize("q", [(0.0, 0.0), (np.pi / 2, -np.pi / 2)])
def test_the_fastest_mode_is_the_plants_own_free_vibration(q):
    plant = _plant()
    predicted, measured = _free_vibration_frequency(plant, np.array(q))
    assert measured == pytest.approx(predicted, rel=1e-3)
    omega, _ = spring_modes(plant, np.array([q]))
    assert omega == pytest.approx(predicted, rel=1e-12)


def test_the_coupled_mode_is_faster_than_the_scalar_two_mass_formula_on_the_2r():
    """At q2 = 0 the arm's inertia couples the joints: the scalar √(k(1/J_rotor + 1/M_jj)) is more
    than 5 % low, so a step chosen from it would be too coarse."""
    plant = _plant()
    q = np.zeros(2)
    omega, joint = spring_modes(plant, q[None])
    d = mujoco.MjData(plant.model)
    d.qpos[:], _ = plant.full_state(q, None)
    mujoco.mj_forward(plant.model, d)
    M = np.zeros((plant.model.nv, plant.model.nv))
    mujoco.mj_fullM(plant.model, d, M)
    J_rotor, J_link = M[plant.rotor_adr, plant.rotor_adr], M[plant.link_adr, plant.link_adr]
    scalar = np.sqrt(K_SPRING * (1 / J_rotor + 1 / J_link)).max()
    assert omega > 1.05 * scalar
    assert joint in (0, 1)


def test_a_rigid_arm_has_no_spring_mode():
    plant = Plant.from_params(ArmParams())
    assert not spring_stiffness(plant).any()

"""Checks of a plant variant before a run: can its drives hold the arm, and is its physics step
fine enough for its springs? Each finding carries the figure that shows it.

* A torque limit below the gravity load (motor side, g(q)/K_r at the start and along the
  reference, from the plant's own model) means the drive cannot hold the arm there: reported as
  a warning, since it may be what a study wants to see.
* An elastic joint is a spring between the rotor and the arm; the fastest mode of all of them
  together, ω² the largest eigenvalue of K v = ω² M(q) v (links and rotors), sets the step. An integrator
  is unstable past ω·h ≈ 2 (semi-implicit Euler) or 2.8 (RK4), and inaccurate well before: past
  :data:`ACCURATE_OMEGA_H` a warning, past the stability bound an error naming the substeps needed.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from jointlab.errors import ConfigError
from jointlab.plant.options import MAX_SUBSTEPS

#: ω·h beyond which each integrator is unstable on an undamped spring (semi-implicit Euler: 2;
#: RK4: 2√2; the implicit ones are stable but damp the spring away).
STABLE_OMEGA_H = {"Euler": 2.0, "implicitfast": 2.0, "implicit": 2.0, "RK4": 2.0 * math.sqrt(2.0)}
#: ω·h beyond which a spring's period is resolved by fewer than ~30 steps: results still run but
#: carry the integrator's error (a warning).
ACCURATE_OMEGA_H = 0.2


def gravity_load(plant, q: np.ndarray) -> np.ndarray:
    """The motor-side torque [N·m] holding the arm still at each row of ``q`` (rows, n): g(q)/K_r."""
    m = plant.model
    d = mujoco.MjData(m)
    gear = np.asarray(m.actuator_gear[:, 0], dtype=float)
    out = np.empty((len(q), plant.n))
    for i, qi in enumerate(q):
        d.qpos[:], d.qvel[:] = plant.full_state(qi, None)
        mujoco.mj_forward(m, d)
        out[i] = d.qfrc_bias[plant.link_adr] / gear  # an elastic drive's spring carries the same load
    return out


def check_plant(plant, q: np.ndarray) -> list[str]:
    """Findings for ``plant`` over the joint positions ``q`` (rows, n) a run will visit (its start
    and its reference). Warnings are returned; a step too coarse for a spring raises ConfigError."""
    opts, findings = plant.options, []
    limit = opts.per_joint("torque_limit", plant.n)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if limit is not None:
        load = np.abs(gravity_load(plant, q))
        worst = load.max(axis=0)
        for j in np.flatnonzero(worst > limit):
            row = int(np.argmax(load[:, j]))
            findings.append(
                f"plant.torque_limit: joint {j + 1}'s drive gives at most {limit[j]:.4g} N·m (motor side) but holding "
                f"the arm at q = {np.array2string(q[row], precision=3)} takes {worst[j]:.4g} N·m: it cannot hold the arm there")
    if opts.elastic:
        findings += _spring_findings(plant, q)
    return findings


def spring_stiffness(plant) -> np.ndarray:
    """The springs' stiffness matrix K [N·m/rad] over MuJoCo's degrees of freedom (links and
    rotors): −∂(passive force)/∂qpos, by central differences at rest (the tendon springs are linear,
    so the difference is exact to rounding). Hinge joints only: qpos and qvel share addresses."""
    m = plant.model
    d = mujoco.MjData(m)
    K = np.zeros((m.nv, m.nv))
    step = 1e-6
    for i in range(m.nv):
        col = []
        for sign in (1.0, -1.0):
            d.qpos[:], d.qvel[:] = m.qpos0, 0.0
            d.qpos[i] += sign * step
            mujoco.mj_forward(m, d)
            col.append(d.qfrc_passive.copy())
        K[:, i] = -(col[0] - col[1]) / (2 * step)
    return 0.5 * (K + K.T)


def spring_modes(plant, q: np.ndarray) -> tuple[float, int]:
    """The fastest vibration mode of the elastic drives over the poses ``q`` (rows, n): its angular
    frequency ω [rad/s], from the coupled eigenproblem K v = ω² M(q) v of the whole arm (links and
    rotors, MuJoCo's mass matrix with the rotors' armature), and the joint whose spring it stretches
    most. On the coupled 2R this is 873 rad/s where the scalar √(k(1/J_rotor + 1/M_jj)) gives 809."""
    from scipy.linalg import eigh

    m = plant.model
    d = mujoco.MjData(m)
    K = spring_stiffness(plant)
    M = np.zeros((m.nv, m.nv))
    best, joint = 0.0, 0
    for qi in np.atleast_2d(q)[:: max(1, len(q) // 50)]:
        d.qpos[:], d.qvel[:] = plant.full_state(qi, None)
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        w2, vec = eigh(K, M)
        top = int(np.argmax(w2))
        if w2[top] > best ** 2:
            stretch = np.abs(vec[plant.rotor_adr, top] - vec[plant.link_adr, top])
            best, joint = math.sqrt(max(w2[top], 0.0)), int(np.argmax(stretch))
    return best, joint


def _spring_findings(plant, q: np.ndarray) -> list[str]:
    m, opts = plant.model, plant.options
    k = opts.per_joint("joint_stiffness", plant.n)
    h = float(m.opt.timestep)
    omega, j = spring_modes(plant, q)  # the whole arm's fastest mode along the run
    out = []
    wh = omega * h
    stable = STABLE_OMEGA_H[opts.integrator]
    figure = (f"joint {j + 1}'s spring (k = {k[j]:.4g} N·m/rad), stretched most by the arm's fastest coupled mode, "
              f"swings at {omega / (2 * math.pi):.4g} Hz (ω = {omega:.4g} rad/s) against a physics step of "
              f"{h:.3g} s: ω·h = {wh:.3g}")
    periods = omega * opts.control_period / ACCURATE_OMEGA_H
    if not math.isfinite(periods) or periods > MAX_SUBSTEPS:  # no substep count resolves this spring
        raise ConfigError(f"plant.joint_stiffness: {figure}; resolving it would take more than {MAX_SUBSTEPS} substeps "
                          f"a period (plant.substeps' bound); expected a softer spring or a shorter control_period")
    need = math.ceil(periods)
    if wh >= stable:
        raise ConfigError(f"plant.substeps: {figure}, past {opts.integrator}'s stability bound {stable:.3g}; "
                          f"use substeps >= {need} (ω·h <= {ACCURATE_OMEGA_H})")
    if wh > ACCURATE_OMEGA_H:
        out.append(f"plant.substeps: {figure} > {ACCURATE_OMEGA_H}: the spring is resolved coarsely; "
                   f"substeps >= {need} resolve it")
    return out

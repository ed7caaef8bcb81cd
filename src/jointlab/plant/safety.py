"""Checks of a plant variant before a run: can its drives hold the arm, and is its physics step
fine enough for its springs? Each finding carries the figure that shows it.

* A torque limit below the gravity load (motor side, g(q)/K_r at the start and along the
  reference, from the plant's own model) means the drive cannot hold the arm there: reported as
  a warning, since it may be what a study wants to see.
* An elastic joint is a spring between two inertias, ω² = k(1/J_rotor + 1/J_link). An integrator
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


def _spring_findings(plant, q: np.ndarray) -> list[str]:
    m, opts = plant.model, plant.options
    d = mujoco.MjData(m)
    k = opts.per_joint("joint_stiffness", plant.n)
    h = float(m.opt.timestep)
    J_link = np.zeros(plant.n)
    M = np.zeros((m.nv, m.nv))
    for qi in q[:: max(1, len(q) // 50)]:  # the smallest link inertia along the run: the fastest spring
        d.qpos[:], d.qvel[:] = plant.full_state(qi, None)
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        diag = M[plant.link_adr, plant.link_adr]
        J_link = diag if not J_link.any() else np.minimum(J_link, diag)
    J_rotor = M[plant.rotor_adr, plant.rotor_adr]
    omega = np.sqrt(k * (1.0 / J_rotor + 1.0 / J_link))
    out = []
    j = int(np.argmax(omega))
    wh = omega[j] * h
    stable = STABLE_OMEGA_H[opts.integrator]
    figure = (f"joint {j + 1}'s spring (k = {k[j]:.4g} N·m/rad) swings at {omega[j] / (2 * math.pi):.4g} Hz "
              f"(ω = {omega[j]:.4g} rad/s) against a physics step of {h:.3g} s: ω·h = {wh:.3g}")
    periods = omega[j] * opts.control_period / ACCURATE_OMEGA_H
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

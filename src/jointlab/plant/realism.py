"""What a real arm adds to the ideal plant's model: dry friction, a payload, and an elastic
transmission with the rotor as its own degree of freedom.

Applied to the plant's ``MjSpec`` before it is compiled (:func:`apply`); the per-period effects
(sensors, delay, the torque limit and the torque-speed line) live in :mod:`jointlab.plant.sensors`
and :mod:`jointlab.plant.actuators`. The torque limit is enforced there alone, once, where the
saturation is also recorded: the MJCF keeps no ``ctrlrange``. The controller's model (Pinocchio)
knows none of this.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from jointlab.arm.mjcf import set_inertial
from jointlab.errors import ConfigError
from jointlab.plant.options import PlantOptions

#: No-slip iterations and tolerance that make MuJoCo's dry friction hold (its soft constraint lets
#: a load creep): on the 2R at 1.2× its gravity load, 10 iterations crept 3e-3 rad in 2 s, these 3e-7.
NOSLIP_ITERATIONS = 100
NOSLIP_TOLERANCE = 1e-10
#: Mass [kg] and inertia [kg·m²] of a rotor body: its inertia is the joint's armature, so the body
#: itself only needs to be valid for MuJoCo (its weight, 1e-8 N, is far below every other force).
ROTOR_MASS, ROTOR_INERTIA = 1e-9, 1e-12


@dataclass(frozen=True)
class Drive:
    """One actuated joint of a spec: its joint, actuator and gear."""

    joint: str
    actuator: str
    gear: float


def drives_of(spec: mujoco.MjSpec) -> list[Drive]:
    """The spec's motors in actuator order (each must drive a hinge by name)."""
    out = []
    for act in spec.actuators:
        if act.trntype != mujoco.mjtTrn.mjTRN_JOINT or not act.target:
            raise ConfigError(f"plant: actuator {act.name!r} does not drive a joint; the [plant] options need joint motors")
        out.append(Drive(act.target, act.name, float(act.gear[0])))
    return out


def apply(spec: mujoco.MjSpec, options: PlantOptions) -> None:
    """Edit ``spec`` (uncompiled) so that its model is the plant ``options`` describe."""
    drives = drives_of(spec)
    n = len(drives)
    options.per_joint("torque_limit", n)  # its count checked against the model's; the drives enforce it
    coulomb = options.per_joint("coulomb", n)
    if coulomb is not None:
        for d, f in zip(drives, coulomb):
            spec.joint(d.joint).frictionloss = float(f)
        spec.option.noslip_iterations = max(spec.option.noslip_iterations, NOSLIP_ITERATIONS)
        spec.option.noslip_tolerance = min(spec.option.noslip_tolerance, NOSLIP_TOLERANCE)
    if options.payload is not None:
        _add_payload(spec, options)
    if options.elastic:
        _make_elastic(spec, drives, options)


def _add_payload(spec: mujoco.MjSpec, options: PlantOptions) -> None:
    site = spec.site("tip")
    if site is None:
        raise ConfigError("plant.payload: the plant's model has no 'tip' site to carry it")
    body = site.parent
    pos = np.asarray(site.pos, dtype=float) + np.asarray(options.payload.offset)
    load = body.add_body(name="payload", pos=pos.tolist())
    set_inertial(load, mass=options.payload.mass, com=(0.0, 0.0, 0.0), inertia=[ROTOR_INERTIA] * 3)  # a point mass


def _make_elastic(spec: mujoco.MjSpec, drives: list[Drive], options: PlantOptions) -> None:
    """Each drive's rotor as a hinge of its own on the link's parent body, at the joint's frame,
    carrying the armature and the viscous friction; a spring (a fixed tendon on rotor − link)
    joins it to the link; the motor drives the rotor."""
    n = len(drives)
    k = options.per_joint("joint_stiffness", n)
    c = options.per_joint("joint_damping", n)
    c = np.zeros(n) if c is None else c
    for i, d in enumerate(drives):
        joint = spec.joint(d.joint)
        if joint.type != mujoco.mjtJoint.mjJNT_HINGE:
            raise ConfigError(f"plant.joint_stiffness: joint {d.joint!r} is not a hinge")
        link = joint.parent
        parent = link.parent
        rotor = parent.add_body(name=f"rotor_{d.joint}", pos=list(link.pos), quat=list(link.quat))
        set_inertial(rotor, mass=ROTOR_MASS, com=(0.0, 0.0, 0.0), inertia=[ROTOR_INERTIA] * 3)
        hinge = rotor.add_joint(name=f"rotor_{d.joint}", type=mujoco.mjtJoint.mjJNT_HINGE, pos=list(joint.pos),
                                axis=list(joint.axis))
        hinge.armature, joint.armature = float(joint.armature), 0.0  # K_r²·J_m moves to the rotor
        hinge.damping, joint.damping = list(joint.damping), [0.0, 0.0, 0.0]  # F_v: the drive's friction
        spec.actuator(d.actuator).target = hinge.name
        spring = spec.add_tendon(name=f"spring_{d.joint}", stiffness=[float(k[i]), 0.0, 0.0], damping=[float(c[i]), 0.0, 0.0])
        spring.wrap_joint(hinge.name, 1.0)
        spring.wrap_joint(d.joint, -1.0)


def joint_addresses(model: mujoco.MjModel, options: PlantOptions) -> tuple[np.ndarray, np.ndarray | None]:
    """qpos/qvel addresses of the link joints (actuator order) and of their rotors (None if rigid)."""
    links, rotors = [], []
    for a in range(model.nu):
        j = int(model.actuator_trnid[a, 0])
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
        if options.elastic:
            link = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name.removeprefix("rotor_"))
            links.append(int(model.jnt_qposadr[link]))
            rotors.append(int(model.jnt_qposadr[j]))
        else:
            links.append(int(model.jnt_qposadr[j]))
    return np.asarray(links), (np.asarray(rotors) if options.elastic else None)

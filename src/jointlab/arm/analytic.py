"""The report's analytic 2R model (its appendix), corrected, and the equations as the report prints them.

The arm is :class:`~jointlab.arm.params.ArmParams` with ``n == 2``: two links in the vertical x-z plane,
hinges about -y, q measured up from the horizontal, gravity along -z. Link i has mass m_i [kg],
length l_i [m], COM at d_i [m] from its proximal joint along the link, and moment of inertia I_i
about its COM [kg·m²] (``params.inertias``; slender rods m·l²/12 by default).

Corrected model (what the tests check against MuJoCo and Pinocchio)::

    a1 = I1 + I2 + m1 d1² + m2 d2² + m2 l1²       [kg·m²]
    a2 = m2 l1 d2                                 [kg·m²]
    a3 = I2 + m2 d2²                              [kg·m²]
    a4 = g (m1 d1 + m2 l1)                        [N·m]
    a5 = g m2 d2                                  [N·m]

    M(q) = [[a1 + 2 a2 c2, a3 + a2 c2], [a3 + a2 c2, a3]] + diag(K_r² J_m)
    C(q, q̇) = a2 s2 [[-q̇2, -(q̇1 + q̇2)], [q̇1, 0]]         (Christoffel form: Ṁ − 2C is skew)
    g(q) = (a4 c1 + a5 c12, a5 c12)

with c2 = cos q2, s2 = sin q2, c1 = cos q1, c12 = cos(q1 + q2).

**Armature.** Unlike the report, :func:`mass_matrix` includes the reflected rotor inertia
K_r²·J_m on its diagonal, because both engines do (MuJoCo's joint ``armature``, Pinocchio's
``model.armature``); :func:`link_mass_matrix` is the report's link-only M(q). The same holds for
:func:`mass_matrix_bar` (diag(a1, a3) + K_r²·J_m), so that ΔM = M − M̄ is the same with or without
the rotors, and the motor-side inertia K_r⁻¹ M̄ K_r⁻¹ is J_m + K_r⁻¹ diag(a1, a3) K_r⁻¹.

Every function broadcasts over leading axes: ``q`` and ``dq`` of shape (..., 2) give vectors of
shape (..., 2) and matrices of shape (..., 2, 2). Units: q [rad], q̇ [rad/s], q̈ [rad/s²],
torques [N·m], inertias [kg·m²].

Functions ending in ``_printed`` reproduce the report's equations exactly as printed, errors
included, for ``tests/test_errata.py`` and ``docs/errata.md``; do not use them for control.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jointlab.errors import ConfigError
from jointlab.arm.params import ArmParams

__all__ = [
    "Coefficients2R",
    "coefficients",
    "link_mass_matrix",
    "mass_matrix",
    "mass_matrix_bar",
    "delta_mass_matrix",
    "mass_matrix_dot",
    "coriolis_matrix",
    "coriolis",
    "gravity",
    "friction",
    "nonlinear",
    "potential_energy",
    "kinetic_energy",
    "motor_side_inertia",
    "motor_side_friction",
    "motor_side_lhs",
    "state_space",
    # as printed
    "rod_inertia_printed",
    "coefficients_printed",
    "mass_matrix_printed",
    "mass_matrix_bar_printed",
    "delta_mass_matrix_printed",
    "coriolis_printed",
    "gravity_printed",
    "motor_side_lhs_printed",
    "motor_side_inertia_printed",
    "state_space_printed",
]


@dataclass(frozen=True)
class Coefficients2R:
    """The five dynamic coefficients of a planar 2R arm (the report's vector a).

    Attributes:
        a1: I1 + I2 + m1 d1² + m2 d2² + m2 l1² [kg·m²] (M11 at q2 = ±pi/2).
        a2: m2 l1 d2 [kg·m²] (amplitude of the cos q2 coupling).
        a3: I2 + m2 d2² [kg·m²] (M22, link 2 about joint 2).
        a4: g (m1 d1 + m2 l1) [N·m] (gravity torque amplitude of q1).
        a5: g m2 d2 [N·m] (gravity torque amplitude of q1 + q2).
    """

    a1: float
    a2: float
    a3: float
    a4: float
    a5: float

    def as_array(self) -> np.ndarray:
        """(a1, a2, a3, a4, a5) as an array of shape (5,)."""
        return np.array([self.a1, self.a2, self.a3, self.a4, self.a5])


def _check(params: ArmParams) -> ArmParams:
    if not isinstance(params, ArmParams):
        raise ConfigError(f"params: expected an ArmParams, got {type(params).__name__}")
    if params.n != 2:
        raise ConfigError(f"params: the analytic model is for a 2R arm, expected n == 2 joints, got n == {params.n}")
    return params


def _vec(x, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (2,):
        raise ConfigError(f"{name}: expected shape (..., 2), got {x.shape}")
    return x


def _mat(m11, m12, m21, m22) -> np.ndarray:
    m11, m12, m21, m22 = np.broadcast_arrays(m11, m12, m21, m22)
    return np.stack([np.stack([m11, m12], -1), np.stack([m21, m22], -1)], -2)


# --- the appendix's forms in a1..a5 (right as printed: both models below use them) ----------------
def _inertial(p: ArmParams, i1: float, i2: float) -> dict[str, float]:
    """a1, a2, a3 of ``p`` with link inertias ``i1``, ``i2`` about their centres [kg·m²]."""
    m1, m2 = p.masses
    l1, _ = p.lengths
    d1, d2 = p.com_offsets
    return {"a1": i1 + i2 + m1 * d1**2 + m2 * d2**2 + m2 * l1**2, "a2": m2 * l1 * d2, "a3": i2 + m2 * d2**2}


def _link_inertia(c: Coefficients2R, q) -> np.ndarray:
    """[[a1 + 2a2 c2, a3 + a2 c2], [a3 + a2 c2, a3]] [kg·m²]."""
    c2 = np.cos(_vec(q, "q")[..., 1])
    return _mat(c.a1 + 2 * c.a2 * c2, c.a3 + c.a2 * c2, c.a3 + c.a2 * c2, c.a3 + 0 * c2)


def _christoffel(c: Coefficients2R, q, dq) -> np.ndarray:
    """a2 s2 [[-q̇2, -(q̇1 + q̇2)], [q̇1, 0]] [kg·m²/s]."""
    q, dq = _vec(q, "q"), _vec(dq, "dq")
    h = c.a2 * np.sin(q[..., 1])
    return _mat(-h * dq[..., 1], -h * (dq[..., 0] + dq[..., 1]), h * dq[..., 0], 0 * h)


def _gravity(c: Coefficients2R, q) -> np.ndarray:
    """(a4 c1 + a5 c12, a5 c12) [N·m]."""
    q = _vec(q, "q")
    c12 = np.cos(q[..., 0] + q[..., 1])
    return np.stack([c.a4 * np.cos(q[..., 0]) + c.a5 * c12, c.a5 * c12], -1)


# --- corrected model ------------------------------------------------------------------------------
def coefficients(params: ArmParams) -> Coefficients2R:
    """The coefficients a1..a5 of ``params`` (corrected forms; see the module docstring)."""
    p = _check(params)
    m1, m2 = p.masses
    l1, _ = p.lengths
    d1, d2 = p.com_offsets
    g = p.gravity
    return Coefficients2R(**_inertial(p, *p.inertias), a4=g * (m1 * d1 + m2 * l1), a5=g * m2 * d2)


def link_mass_matrix(params: ArmParams, q) -> np.ndarray:
    """The links' inertia matrix M(q) without rotors, as in the report's appendix [kg·m²]."""
    return _link_inertia(coefficients(params), q)


def mass_matrix(params: ArmParams, q) -> np.ndarray:
    """M(q) = link inertia + diag(K_r² J_m) [kg·m²], as MuJoCo's mj_fullM and Pinocchio's crba give it."""
    return link_mass_matrix(params, q) + np.diag(params.armature)


def mass_matrix_bar(params: ArmParams) -> np.ndarray:
    """M̄: the constant diagonal part of M, diag(a1, a3) + diag(K_r² J_m) [kg·m²], shape (2, 2)."""
    c = coefficients(params)
    return np.diag([c.a1, c.a3]) + np.diag(params.armature)


def delta_mass_matrix(params: ArmParams, q) -> np.ndarray:
    """ΔM(q) = M(q) − M̄ = [[2 a2 c2, a3 + a2 c2], [a3 + a2 c2, 0]] [kg·m²]."""
    return mass_matrix(params, q) - mass_matrix_bar(params)


def mass_matrix_dot(params: ArmParams, q, dq) -> np.ndarray:
    """Ṁ = (∂M/∂q2) q̇2 = -a2 s2 q̇2 [[2, 1], [1, 0]] [kg·m²/s]."""
    c = coefficients(params)
    q, dq = _vec(q, "q"), _vec(dq, "dq")
    h = -c.a2 * np.sin(q[..., 1]) * dq[..., 1]
    return _mat(2 * h, h, h, 0 * h)


def coriolis_matrix(params: ArmParams, q, dq) -> np.ndarray:
    """C(q, q̇) in Christoffel form [kg·m²/s]: a2 s2 [[-q̇2, -(q̇1 + q̇2)], [q̇1, 0]]; Ṁ − 2C is skew."""
    return _christoffel(coefficients(params), q, dq)


def coriolis(params: ArmParams, q, dq) -> np.ndarray:
    """C(q, q̇)q̇ [N·m] = a2 s2 (-(2 q̇1 q̇2 + q̇2²), q̇1²)."""
    dq = _vec(dq, "dq")
    return np.einsum("...ij,...j->...i", coriolis_matrix(params, q, dq), dq)


def gravity(params: ArmParams, q) -> np.ndarray:
    """g(q) = (a4 cos q1 + a5 cos(q1 + q2), a5 cos(q1 + q2)) [N·m] (q up from the horizontal)."""
    return _gravity(coefficients(params), q)


def friction(params: ArmParams, dq) -> np.ndarray:
    """F_v q̇ [N·m], joint side."""
    _check(params)
    return np.asarray(params.viscous_friction) * _vec(dq, "dq")


def nonlinear(params: ArmParams, q, dq) -> np.ndarray:
    """n(q, q̇) = C(q, q̇)q̇ + F_v q̇ + g(q) [N·m] (the report's eq. 7)."""
    return coriolis(params, q, dq) + friction(params, dq) + gravity(params, q)


def potential_energy(params: ArmParams, q) -> np.ndarray:
    """Gravitational potential energy [J], zero with both links horizontal: U with ∂U/∂q = g(q)."""
    c = coefficients(params)
    q = _vec(q, "q")
    return c.a4 * np.sin(q[..., 0]) + c.a5 * np.sin(q[..., 0] + q[..., 1])


def kinetic_energy(params: ArmParams, q, dq) -> np.ndarray:
    """½ q̇ᵀ M(q) q̇ [J], rotors included."""
    dq = _vec(dq, "dq")
    return 0.5 * np.einsum("...i,...ij,...j->...", dq, mass_matrix(params, q), dq)


# --- decentralized motor-side model (eq. 11-15, corrected) ----------------------------------------
def motor_side_inertia(params: ArmParams) -> np.ndarray:
    """M_m = J_m + K_r⁻¹ diag(a1, a3) K_r⁻¹ = K_r⁻¹ M̄ K_r⁻¹ with the rotors in M̄ [kg·m²], motor side."""
    kinv = np.diag(1.0 / np.asarray(_check(params).gear_ratios))
    return kinv @ mass_matrix_bar(params) @ kinv


def motor_side_friction(params: ArmParams) -> np.ndarray:
    """F_m = K_r⁻¹ F_v K_r⁻¹ [N·m·s/rad], motor side."""
    kinv = np.diag(1.0 / np.asarray(_check(params).gear_ratios))
    return kinv @ np.diag(params.viscous_friction) @ kinv


def motor_side_lhs(params: ArmParams, q, dq, ddq) -> np.ndarray:
    """Left side of eq. 5, corrected: K⁻¹MK⁻¹q̈_m + K⁻¹CK⁻¹q̇_m + K⁻¹F_vK⁻¹q̇_m + K⁻¹g = tau_m [N·m].

    ``q``, ``dq``, ``ddq`` are joint-side; q_m = K_r q. M includes the rotors (so the J_m q̈_m term
    of the motor is in K⁻¹MK⁻¹q̈_m).
    """
    kinv = np.diag(1.0 / np.asarray(_check(params).gear_ratios))
    kr = np.asarray(params.gear_ratios)
    dqm, ddqm = kr * _vec(dq, "dq"), kr * _vec(ddq, "ddq")
    mv = np.einsum
    return (
        mv("ij,...jk,kl,...l->...i", kinv, mass_matrix(params, q), kinv, ddqm)
        + mv("ij,...jk,kl,...l->...i", kinv, coriolis_matrix(params, q, dq), kinv, dqm)
        + dqm @ (kinv @ np.diag(params.viscous_friction) @ kinv).T
        + gravity(params, q) @ kinv.T
    )


def state_space(params: ArmParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the decentralized model M_m q̈_m + F_m q̇_m = u, state x = (q_m, q̇_m).

    A = [[0, I], [0, −M_m⁻¹ F_m]] [1/s], B = [[0], [+M_m⁻¹]] [1/(kg·m²)], with M_m including J_m.
    """
    mm = motor_side_inertia(params)
    fm = motor_side_friction(params)
    return _ab(mm, fm, sign=+1.0)


def _ab(mm: np.ndarray, fm: np.ndarray, *, sign: float) -> tuple[np.ndarray, np.ndarray]:
    n = mm.shape[0]
    minv = np.linalg.inv(mm)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, n)), -minv @ fm]])
    b = np.vstack([np.zeros((n, n)), sign * minv])
    return a, b


# --- the report's equations as printed (errors included) -------------------------------------------
def rod_inertia_printed(mass, length):
    """Appendix: I_zz = (l/12)·m·l² [kg·m³ -- dimensionally wrong]; correct is m·l²/12."""
    return (np.asarray(length) / 12.0) * np.asarray(mass) * np.asarray(length) ** 2


def coefficients_printed(params: ArmParams, *, printed_inertia: bool = True) -> Coefficients2R:
    """Appendix vector a as printed: a4 = g(m1 l1 + m2 d1), a5 = g m2 l2, and (by default) the
    printed I_zz = (l/12)·m·l² in a1 and a3 instead of ``params.inertias``. a1..a3 are as printed,
    which is the correct form."""
    p = _check(params)
    m1, m2 = p.masses
    l1, l2 = p.lengths
    d1, _ = p.com_offsets
    if printed_inertia:
        i1, i2 = (float(rod_inertia_printed(m, l)) for m, l in zip(p.masses, p.lengths))
    else:
        i1, i2 = p.inertias
    g = p.gravity
    return Coefficients2R(**_inertial(p, i1, i2), a4=g * (m1 * l1 + m2 * d1), a5=g * m2 * l2)


def mass_matrix_printed(c: Coefficients2R, q) -> np.ndarray:
    """Appendix M(q) = [[a1 + 2a2 c2, a3 + a2 c2], [a3 + a2 c2, a3]] (links only) [kg·m²]."""
    return _link_inertia(c, q)


def mass_matrix_bar_printed(c: Coefficients2R) -> np.ndarray:
    """Appendix M̄ = diag(a1, a3) [kg·m²]."""
    return np.diag([c.a1, c.a3])


def delta_mass_matrix_printed(c: Coefficients2R, q) -> np.ndarray:
    """Appendix ΔM(q) = [[2a2 c2, a3 + a2 c2], [a3 + a2 c2, 0]] [kg·m²]."""
    c2 = np.cos(_vec(q, "q")[..., 1])
    return _mat(2 * c.a2 * c2, c.a3 + c.a2 * c2, c.a3 + c.a2 * c2, 0 * c2)


def coriolis_printed(c: Coefficients2R, q, dq) -> np.ndarray:
    """Appendix "C(q, q̇) q̇" as printed: a 2×2 matrix [[-a2 s2 q̇2, -a2 s2 (q̇1+q̇2)], [a2 s2 q̇1, 0]]
    (the Christoffel C(q, q̇) itself, not the vector C(q, q̇)q̇)."""
    return _christoffel(c, q, dq)


def gravity_printed(c: Coefficients2R, q) -> np.ndarray:
    """Appendix g(q) = (a4 c1 + a5 c12, a5 c12) [N·m] (the form is right; feed it printed a4, a5)."""
    return _gravity(c, q)


def motor_side_lhs_printed(params: ArmParams, q, dq, ddq) -> np.ndarray:
    """Left side of eq. 5 exactly as printed, with the friction term K⁻¹F_vK⁻¹ not multiplied by q̇_m.

    The friction term is then a (2, 2) matrix and numpy broadcasting makes the result (..., 2, 2):
    the printed equation does not type-check as a torque vector.
    """
    kinv = np.diag(1.0 / np.asarray(_check(params).gear_ratios))
    kr = np.asarray(params.gear_ratios)
    dqm, ddqm = kr * _vec(dq, "dq"), kr * _vec(ddq, "ddq")
    mv = np.einsum
    vec = (
        mv("ij,...jk,kl,...l->...i", kinv, mass_matrix(params, q), kinv, ddqm)
        + mv("ij,...jk,kl,...l->...i", kinv, coriolis_matrix(params, q, dq), kinv, dqm)
        + gravity(params, q) @ kinv.T
    )
    return vec[..., None, :] + kinv @ np.diag(params.viscous_friction) @ kinv


def motor_side_inertia_printed(params: ArmParams) -> np.ndarray:
    """M_m = K_r⁻¹ M̄ K_r⁻¹ with the appendix's M̄ = diag(a1, a3): no rotor inertia J_m [kg·m²]."""
    kinv = np.diag(1.0 / np.asarray(_check(params).gear_ratios))
    c = coefficients(params)
    return kinv @ np.diag([c.a1, c.a3]) @ kinv


def state_space_printed(params: ArmParams) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of eq. 15 as printed: M_m without J_m and B = [[0], [−M_m⁻¹]]."""
    return _ab(motor_side_inertia_printed(params), motor_side_friction(params), sign=-1.0)

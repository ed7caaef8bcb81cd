"""The controller's model of the arm: Pinocchio, built from a URDF written from (perturbed) parameters.

Pinocchio's rigid-body terms are completed the same way the MuJoCo plant has them:

* the reflected rotor inertia K_r²·J_m is set as ``model.armature``, which Pinocchio's ``crba``,
  ``rnea`` and ``aba`` add to the diagonal of M(q) exactly as MuJoCo adds a joint's ``armature``;
* joint friction F_v q̇, which ``nonLinearEffects`` leaves out, is added here to n(q, q̇).

All quantities are on the joint side, in SI: M [kg·m²], torques [N·m].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from jointlab.errors import ModelError
from jointlab.params import ArmParams
from jointlab.urdf import arm_urdf, params_from_urdf


@dataclass
class ControllerModel:
    """Dynamics of an arm as the controller sees it (Pinocchio).

    Build with :meth:`from_params` or :meth:`from_urdf`. Methods take joint positions ``q`` [rad]
    and velocities ``dq`` [rad/s] of shape (n,) and return new arrays.
    """

    params: ArmParams
    urdf: str = field(repr=False)
    model: pin.Model = field(repr=False)
    data: pin.Data = field(repr=False)

    @classmethod
    def from_params(cls, params: ArmParams) -> "ControllerModel":
        """The model of ``params``, through the URDF text :func:`jointlab.urdf.arm_urdf` writes."""
        return cls._build(params, arm_urdf(params))

    @classmethod
    def from_urdf(cls, path: str | Path, *, gravity: float | None = None) -> "ControllerModel":
        """The model in a URDF file written by jointlab (drives included)."""
        params = params_from_urdf(Path(path), gravity=gravity)
        return cls._build(params, Path(path).read_text())

    @classmethod
    def _build(cls, params: ArmParams, urdf: str) -> "ControllerModel":
        try:
            model = pin.buildModelFromXML(urdf)
        except Exception as exc:  # Pinocchio raises plain RuntimeError/ValueError
            raise ModelError(f"Pinocchio could not build the URDF: {exc}") from None
        if model.nv != params.n:
            raise ModelError(f"URDF has {model.nv} joints, parameters declare {params.n}")
        model.gravity.linear = np.array([0.0, 0.0, -params.gravity])
        model.armature = np.asarray(params.armature, dtype=float)
        return cls(params=params, urdf=urdf, model=model, data=model.createData())

    @property
    def n(self) -> int:
        return self.params.n

    # --- dynamics, joint side -------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) including the reflected rotor inertia on its diagonal [kg·m²], shape (n, n)."""
        return pin.crba(self.model, self.data, np.asarray(q, dtype=float)).copy()

    def coriolis_matrix(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, q̇) [kg·m²/s], Pinocchio's Christoffel-consistent factorisation (Ṁ − 2C skew)."""
        return pin.computeCoriolisMatrix(self.model, self.data, np.asarray(q, float), np.asarray(dq, float)).copy()

    def coriolis(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """C(q, q̇)q̇ [N·m]."""
        return self.nonlinear(q, dq) - self.gravity(q) - self.friction(dq)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) [N·m]."""
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, float)).copy()

    def friction(self, dq: np.ndarray) -> np.ndarray:
        """F_v q̇ [N·m]."""
        return np.asarray(self.params.viscous_friction) * np.asarray(dq, float)

    def nonlinear(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """n(q, q̇) = C(q, q̇)q̇ + F_v q̇ + g(q) [N·m] (eq. 7)."""
        dq = np.asarray(dq, float)
        return pin.nonLinearEffects(self.model, self.data, np.asarray(q, float), dq) + self.friction(dq)

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """M(q)q̈ + n(q, q̇) [N·m]: the joint torque for acceleration ``ddq`` [rad/s²]."""
        dq = np.asarray(dq, float)
        return pin.rnea(self.model, self.data, np.asarray(q, float), dq, np.asarray(ddq, float)) + self.friction(dq)

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = M⁻¹(τ − n) [rad/s²] for joint torque ``tau`` [N·m]."""
        dq = np.asarray(dq, float)
        tau = np.asarray(tau, float) - self.friction(dq)
        return pin.aba(self.model, self.data, np.asarray(q, float), dq, tau).copy()

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """Position of the arm's tip in the world frame [m], shape (3,)."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        return self.data.oMf[self.model.getFrameId("tip")].translation.copy()

    def write_urdf(self, path: str | Path) -> Path:
        """Write the exact URDF this model was built from."""
        path = Path(path)
        path.write_text(self.urdf)
        return path

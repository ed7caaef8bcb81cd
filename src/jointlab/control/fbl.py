"""Feedback linearization (computed torque), the report's eq. 8.

tau = M(q)(q̈_d + K_d ė + K_p e) + n(q, q̇), with e = q_d − q, and tau_m = K_r⁻¹ tau. With an exact
model the closed loop is ë + K_d ė + K_p e = 0 on every joint. M(q)y + C q̇ + g is one Pinocchio
``rnea``; the friction F_v q̇ is added to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from jointlab.control import kernels
from jointlab.control.base import Controller, Gains, each_model, per_joint


@dataclass(frozen=True)
class FblGains(Gains):
    """Outer-loop gains: kp [1/s²], kd [1/s], one number or one per joint."""

    kp: float | tuple[float, ...] = 22500.0
    kd: float | tuple[float, ...] = 300.0


class FeedbackLinearization(Controller):
    name = "fbl"
    gains_type = FblGains
    per_row = ("y_ref",)
    setup_keys = ("kp", "kd", "y_ref", "fv", "inv_gear", "y", "tau_model")

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)
        self.kp = per_joint(f"{self.name}.kp", gains.kp, self.n, strict=True)
        self.kd = per_joint(f"{self.name}.kd", gains.kd, self.n, strict=True)

    def setup(self, ref):
        n = self.n
        return {
            "kp": self.kp, "kd": self.kd,
            "y_ref": ref.ddq + self.kd * ref.dq + self.kp * ref.q,  # the reference part of y [rad/s²]
            "fv": np.asarray(self.model.drives.viscous_friction, dtype=float),
            "inv_gear": 1.0 / self.gear,
            "y": np.zeros(n), "tau_model": np.zeros(n),
        }

    @staticmethod
    def prepare(p):
        p.y_rows = p.rows(p.y)

    @staticmethod
    def law(p, k, x, out):
        kernels.outer_loop(k, x, p.y, p.kp, p.kd, p.y_ref)  # y = q̈_d + K_d ė + K_p e
        each_model(p, pin.rnea, p.tau_model, p.q_rows, p.dq_rows, p.y_rows)  # M(q) y + C q̇ + g
        kernels.joint_to_motor(x, p.tau_model, p.fv, p.inv_gear, out)  # K_r⁻¹(tau + F_v q̇)

"""Feedback linearization (computed torque), the report's eq. 8.

tau = M(q)(q̈_d + K_d ė + K_p e) + n(q, q̇), with e = q_d − q, and tau_m = K_r⁻¹ tau. With an exact
model the closed loop is ë + K_d ė + K_p e = 0 on every joint.
"""

from __future__ import annotations

from dataclasses import dataclass


from jointlab.controllers.base import Controller, Gains, per_joint


@dataclass(frozen=True)
class FblGains(Gains):
    """Outer-loop gains: kp [1/s²], kd [1/s], one number or one per joint."""

    kp: float | tuple[float, ...] = 22500.0
    kd: float | tuple[float, ...] = 300.0


class FeedbackLinearization(Controller):
    name = "fbl"
    gains_type = FblGains

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)
        self.kp = per_joint(f"{self.name}.kp", gains.kp, self.n, strict=True)
        self.kd = per_joint(f"{self.name}.kd", gains.kd, self.n, strict=True)

    def compute(self, t, q, dq, qd, dqd, ddqd):
        y = ddqd + self.kd * (dqd - dq) + self.kp * (qd - q)
        return self.model.inverse_dynamics(q, dq, y) / self.gear

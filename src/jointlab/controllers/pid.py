"""PID on the joint error: the report's named cure for PD's gravity offset.

tau = K_p e + K_i ∫e dt + K_d ė; the integral is advanced by one control period per step
(forward Euler) and clamped to ±``integral_limit`` [rad·s] against wind-up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jointlab.controllers.base import Controller, Gains, per_joint


@dataclass(frozen=True)
class PidGains(Gains):
    """kp [N·m/rad], ki [N·m/(rad·s)], kd [N·m·s/rad], integral_limit [rad·s]."""

    kp: float | tuple[float, ...] = 500.0
    ki: float | tuple[float, ...] = 500.0
    kd: float | tuple[float, ...] = 100.0
    integral_limit: float | tuple[float, ...] = 10.0


class PID(Controller):
    name = "pid"
    gains_type = PidGains

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)
        self.kp = per_joint(f"{self.name}.kp", gains.kp, self.n, strict=True)
        self.ki = per_joint(f"{self.name}.ki", gains.ki, self.n)
        self.kd = per_joint(f"{self.name}.kd", gains.kd, self.n)
        self.limit = per_joint(f"{self.name}.integral_limit", gains.integral_limit, self.n, strict=True)
        self.integral = np.zeros(self.n)

    def reset(self):
        super().reset()
        self.integral[:] = 0.0

    def compute(self, t, q, dq, qd, dqd, ddqd):
        e = qd - q
        tau = self.kp * e + self.ki * self.integral + self.kd * (dqd - dq)
        np.clip(self.integral + e * self.dt, -self.limit, self.limit, out=self.integral)
        return tau / self.gear

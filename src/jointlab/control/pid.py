"""PID on the joint error: the report's named cure for PD's gravity offset.

tau = K_p e + K_i ∫e dt + K_d ė; the integral is advanced by one control period per step
(forward Euler, after the torque of that step is computed) and clamped to ±``integral_limit``
[rad·s]. On a plant with torque limits it is also held where the drive limited the previous
period's torque and the error would push the command further out (conditional integration).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jointlab.control import kernels
from jointlab.control.base import Controller, Gains, affine_setup, per_joint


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
    per_row = ("ff", "dt_qd")
    setup_keys = ("G", "ff", "ki", "dt_qd", "limit", "integral")
    kernel = kernels.pid

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)
        self.kp = per_joint(f"{self.name}.kp", gains.kp, self.n, strict=True)
        self.ki = per_joint(f"{self.name}.ki", gains.ki, self.n)
        self.kd = per_joint(f"{self.name}.kd", gains.kd, self.n)
        self.limit = per_joint(f"{self.name}.integral_limit", gains.integral_limit, self.n, strict=True)

    def setup(self, ref):
        kp, kd = self.kp / self.gear, self.kd / self.gear
        return {
            **affine_setup(np.hstack([np.diag(kp), np.diag(kd)]), ref.q * kp + ref.dq * kd),
            "ki": self.ki / self.gear,
            "dt_qd": ref.q * self.dt,
            "limit": self.limit,
            "integral": np.zeros(self.n),  # ∫e dt [rad·s], the law's state
        }

    @staticmethod
    def kernel_args(p):
        return p.G, p.ff, p.ki, p.integral, p.dt_qd, p.dt, p.limit, p.saturated, p.saturating

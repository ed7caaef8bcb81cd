"""Model-free PD on the joint error (section 2.1): tau = K_p e + K_d ė, tau_m = K_r⁻¹ tau."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jointlab.control import kernels
from jointlab.control.base import Controller, Gains, affine_setup, per_joint


@dataclass(frozen=True)
class PdGains(Gains):
    """Joint-side gains: kp [N·m/rad], kd [N·m·s/rad], one number or one per joint."""

    kp: float | tuple[float, ...] = 500.0
    kd: float | tuple[float, ...] = 100.0


class PD(Controller):
    """tau_m = K_r⁻¹[K_p (q_d − q) + K_d (q̇_d − q̇)], as ff[k] − G x with ff = K_r⁻¹(K_p q_d + K_d q̇_d)."""

    name = "pd"
    gains_type = PdGains
    per_row = ("ff",)
    setup_keys = ("G", "ff")
    kernel = kernels.affine  # ff[k] − G x

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)
        self.kp = per_joint(f"{self.name}.kp", gains.kp, self.n, strict=True)
        self.kd = per_joint(f"{self.name}.kd", gains.kd, self.n)

    def setup(self, ref):
        kp, kd = self.kp / self.gear, self.kd / self.gear
        return affine_setup(np.hstack([np.diag(kp), np.diag(kd)]), ref.q * kp + ref.dq * kd)

    @staticmethod
    def kernel_args(p):
        return p.G, p.ff

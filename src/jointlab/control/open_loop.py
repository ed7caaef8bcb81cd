"""Open-loop torques of the report's small experiments: zero torque (its Fig. 6, free evolution)
and pure model compensation u = n(q, q̇) (its Fig. 1), which holds the arm still where the
model is exact and lets it drift where it is not."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from jointlab.control import kernels
from jointlab.control.base import Controller, Gains, each_model


@dataclass(frozen=True)
class NoGains(Gains):
    """These controllers take no gains."""


class ZeroTorque(Controller):
    name = "zero"
    gains_type = NoGains
    setup_keys = ()

    @staticmethod
    def law(p, k, x, out):
        out[:] = 0.0


class ModelCompensation(Controller):
    """tau_m = K_r⁻¹ n(q, q̇) = K_r⁻¹[C(q, q̇)q̇ + F_v q̇ + g(q)]."""

    name = "model_comp"
    gains_type = NoGains
    setup_keys = ("fv", "inv_gear", "nle")

    def setup(self, ref):
        return {"fv": np.asarray(self.model.drives.viscous_friction, dtype=float), "inv_gear": 1.0 / self.gear,
                "nle": np.zeros(self.n)}

    @staticmethod
    def law(p, k, x, out):
        each_model(p, pin.nonLinearEffects, p.nle, p.q_rows, p.dq_rows)
        kernels.joint_to_motor(x, p.nle, p.fv, p.inv_gear, out)

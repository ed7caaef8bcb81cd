"""PD with gravity compensation from the controller's model: tau = K_p e + K_d ė + g(q)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from jointlab.control import kernels
from jointlab.control.base import each_model
from jointlab.control.pd import PD, PdGains


class PDGravity(PD):
    name = "pd_g"
    gains_type = PdGains
    setup_keys = PD.setup_keys + ("inv_gear", "g")

    def setup(self, ref):
        return {**super().setup(ref), "inv_gear": 1.0 / self.gear, "g": np.zeros(self.n)}

    @staticmethod
    def law(p, k, x, out):
        kernels.affine(k, x, out, p.G, p.ff)  # ff[k] − G x
        each_model(p, pin.computeGeneralizedGravity, p.g, p.q_rows)
        kernels.add_scaled(out, p.g, p.inv_gear)  # out += K_r⁻¹ g(q)

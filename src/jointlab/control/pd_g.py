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

    def setup(self, ref):
        return {**super().setup(ref), "inv_gear": 1.0 / self.gear, "g": np.zeros(self.n)}

    @staticmethod
    def prepare(p):
        p.affine = kernels.bind(kernels.affine, 0, p.x, p.u, p.G, p.ff)
        p.add_scaled = kernels.bind(kernels.add_scaled, p.u, p.g, p.inv_gear)

    @staticmethod
    def law(p, k, x, out):
        p.affine(k, x, out, p.G, p.ff)  # ff[k] − G x  (kernels.affine)
        each_model(p, pin.computeGeneralizedGravity, p.g, p.q_rows)
        p.add_scaled(out, p.g, p.inv_gear)  # out += K_r⁻¹ g(q)  (kernels.add_scaled)

    compiled = staticmethod(lambda p: None)  # the model's gravity: not a kernel alone

"""Pole placement with the sliding-mode robust term (the report's eq. 21-24, after Ouyang et al.).

tau_m = K(x_d − x) + d̂ + K_s sat(S, φ), with the sliding surface S = γe + ė (joint side, e = q_d − q)
and the boundary-layer saturation sat(S, φ) = sign(S) where |S| > φ, S/φ inside. The disturbance
term d̂ of eq. 20 is part of eq. 23; ``disturbance_rejection = false`` drops it (pp + SM alone).
S is logged as ``s1..sn`` [rad/s], d̂ as ``d1..dn`` (zero when dropped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from jointlab.control import kernels
from jointlab.control.base import check_flag, each_model, per_joint
from jointlab.control.pp_dr import PolePlacementDR, PpDrGains, add_measured_disturbance, prepare_rejection


@dataclass(frozen=True)
class PpSmGains(PpDrGains):
    """As pole placement with disturbance rejection (its acceleration choice included), plus
    gamma [1/s], ks [N·m, motor side], phi [rad/s] (boundary layer), disturbance_rejection (bool)."""

    gamma: float | tuple[float, ...] = 20.0
    ks: float | tuple[float, ...] = 20.0
    phi: float | tuple[float, ...] = 1.0
    disturbance_rejection: bool = True


class PolePlacementSM(PolePlacementDR):
    name = "pp_sm"
    gains_type = PpSmGains
    internal_names = ("s", "d")
    setup_keys = PolePlacementDR.setup_keys + ("both", "ks", "ks_phi", "reject")

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)
        self.gamma = per_joint(f"{self.name}.gamma", gains.gamma, self.n, strict=True)
        self.ks = per_joint(f"{self.name}.ks", gains.ks, self.n)
        self.phi = per_joint(f"{self.name}.phi", gains.phi, self.n, strict=True)
        self.reject = check_flag(f"{self.name}.disturbance_rejection", gains.disturbance_rejection)

    def setup(self, ref):
        """One matrix product gives the feedback and the sliding surface together: the rows of G
        are [K scaled by K_r; (γ, 1)] and ff's are [K x_d; γ q_d + q̇_d], so ff[k] − G x = (K(x_d − x), S)."""
        n = self.n
        out = super().setup(ref)
        s_gain = np.hstack([np.diag(self.gamma), np.eye(n)])
        out["G"] = np.vstack([out["G"], s_gain])
        out["ff"] = np.hstack([out["ff"], self.gamma * ref.q + ref.dq])
        out.update(both=np.zeros(2 * n), ks=self.ks, ks_phi=self.ks / self.phi, reject=np.array(self.reject))
        return out

    @staticmethod
    def prepare(p):
        prepare_rejection(p)

    @staticmethod
    def law(p, k, x, out):
        # K(x_d − x) + ks·sat(S/φ) = K(x_d − x) + clip(S·ks/φ, −ks, ks) for ks >= 0
        if p.reject_any and not p.measured_any:  # eq. 23 on q̈_d: the model call, then one kernel
            each_model(p, pin.rnea, p.tau_model, p.q_rows, p.dq_rows, p.ddqd[k])
            kernels.sliding_disturbance(k, x, out, p.G, p.ff, p.both, p.ks_phi, p.ks, p.internals["s"], p.internals["d"],
                                  p.tau_model, p.inv_gear, p.inertial, p.reject_mask)
            return
        kernels.sliding_mode(k, x, out, p.G, p.ff, p.both, p.ks_phi, p.ks, p.internals["s"])
        if p.reject_any:  # on the measured acceleration (d̂ stays zero without rejection)
            add_measured_disturbance(p, k, out)


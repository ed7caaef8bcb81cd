"""PD with gravity compensation from the controller's model: tau = K_p e + K_d ė + g(q)."""

from __future__ import annotations

from jointlab.controllers.pd import PD, PdGains


class PDGravity(PD):
    name = "pd_g"
    gains_type = PdGains

    def compute(self, t, q, dq, qd, dqd, ddqd):
        return (self.joint_torque(q, dq, qd, dqd) + self.model.gravity(q)) / self.gear

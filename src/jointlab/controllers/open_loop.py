"""Open-loop torques of the report's small experiments: zero torque (its Fig. 6, free evolution)
and pure model compensation u = n(q, q̇) (its Fig. 1), which holds the arm still where the
model is exact and lets it drift where it is not."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jointlab.controllers.base import Controller, Gains


@dataclass(frozen=True)
class NoGains(Gains):
    """These controllers take no gains."""


class ZeroTorque(Controller):
    name = "zero"
    gains_type = NoGains

    def compute(self, t, q, dq, qd, dqd, ddqd):
        return np.zeros(self.n)


class ModelCompensation(Controller):
    name = "model_comp"
    gains_type = NoGains

    def compute(self, t, q, dq, qd, dqd, ddqd):
        return self.model.nonlinear(q, dq) / self.gear

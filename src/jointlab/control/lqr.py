"""Decentralized LQR on the motor-side linear model (the report's eq. 25-26).

K = R⁻¹BᵀS from the continuous Riccati equation (``control.lqr``), or from the discrete one at the
control step (``c2d`` ZOH, then ``control.dlqr``). The law is eq. 17, tau_m = K(x_d − x), with the
disturbance term d̂ of eq. 20 added when ``disturbance_rejection = true`` (the report mentions
it but its LQR experiments run without it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from jointlab import checks
from jointlab.control import design, kernels
from jointlab.control.base import Gains
from jointlab.control.pp_dr import PolePlacementDR, affine_with_disturbance, prepare_rejection


def _weight(field: str, value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        checks.refuse(field, "a number, a diagonal or a matrix", value)
    return checks.array(field, value, finite=False, what="a number, a diagonal or a matrix")


@dataclass(frozen=True)
class LqrGains(Gains):
    """Q: state weight (number × I, 2n diagonal or 2n×2n), R: input weight (number, n diagonal or
    n×n); design: continuous | discrete; disturbance_rejection: add d̂ (eq. 20); feedforward: as
    pole placement's; acceleration, acceleration_cutoff_hz: the q̈ d̂ is computed with, as pp_dr's."""

    Q: Any = 1.0
    R: Any = 1.0
    design: str = "continuous"
    reference_scaling: str = "state"
    disturbance_rejection: bool = False
    feedforward: bool = False
    acceleration: str = "reference"
    acceleration_cutoff_hz: float = 10.0


class LQR(PolePlacementDR):
    name = "lqr"
    gains_type = LqrGains
    internal_names = ("d",)
    setup_keys = PolePlacementDR.setup_keys + ("reject",)

    def __init__(self, gains, model, *, dt):
        self.reject = checks.flag("lqr.disturbance_rejection", gains.disturbance_rejection)
        super().__init__(gains, model, dt=dt)

    def _design(self, gains):
        Q = _weight(f"{self.name}.Q", gains.Q)
        R = _weight(f"{self.name}.R", gains.R)
        return design.lqr_gains(self.linear, Q, R, discrete=self.design_kind == "discrete", dt=self.dt)

    def setup(self, ref):
        return {**super().setup(ref), "reject": np.array(self.reject)}

    @staticmethod
    def prepare(p):
        prepare_rejection(p)

    @staticmethod
    def law(p, k, x, out):
        if p.reject_any:
            affine_with_disturbance(p, k, x, out)
        else:  # d̂ stays zero
            kernels.affine(k, x, out, p.G, p.ff)

    def describe(self):
        out = super().describe()
        out["S"] = np.asarray(self.design.S).tolist()
        return out

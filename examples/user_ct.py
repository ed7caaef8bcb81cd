"""A controller written by a user: computed torque with a PD outer loop, in jointlab's one-law style.

    tau   = M̂(q) (q̈_d + K_d ė + K_p e) + n̂(q, q̇) + F̂_v q̇        (joint side, e = q_d − q)
    tau_m = K_r⁻¹ tau                                              (motor side: what the plant takes)

M̂, n̂ (Coriolis, centrifugal, gravity) and F̂_v come from the controller's model (Pinocchio; the
perturbed one under model mismatch): ``M̂ y + n̂`` is one ``pinocchio.rnea(q, q̇, y)`` call. With an
exact model the error obeys ë + K_d ė + K_p e = 0 on every joint.

Use it from an experiment file beside this one (``type = "user_ct:ComputedTorque"``), or from Python::

    import jointlab
    from user_ct import ComputedTorque, CtGains     # examples/ on sys.path, or beside the notebook
    exp = jointlab.load("regulation", controllers=["fbl"])
    exp = jointlab.with_controller(exp, ComputedTorque, CtGains(kp=900.0, kd=60.0))
    res = jointlab.run(exp)                         # a temporary folder, removed with res
    res.summary()

The model terms used here by hand have helpers in :mod:`jointlab.control.model_helpers`
(``inverse_dynamics(p, q, dq, y, out)`` is this rnea call plus the friction); see
docs/controllers.md and examples/slotine_li.py.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from jointlab.control import Controller, Gains, per_joint
from jointlab.control.base import each_model


@dataclass(frozen=True)
class CtGains(Gains):
    """Outer-loop gains: kp [1/s²], kd [1/s], one number or one per joint (both > 0)."""

    kp: float | tuple[float, ...] = 400.0
    kd: float | tuple[float, ...] = 40.0


class ComputedTorque(Controller):
    """Computed torque with a PD outer loop (the user's own, beside the built-in ``fbl``)."""

    name = "user_ct"
    gains_type = CtGains
    per_row = ("y_ref",)  # one row per control step
    setup_keys = ("kp", "kd", "y_ref", "fv", "inv_gear", "y", "tmp", "tau_model")  # what setup returns

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)  # checks the gains' type and dt
        # the gains checked as the built-ins check theirs: one-line errors naming the field
        self.kp = per_joint(f"{self.name}.kp", gains.kp, self.n, strict=True)
        self.kd = per_joint(f"{self.name}.kd", gains.kd, self.n, strict=True)

    def setup(self, ref):
        """Everything the law reads, computed once for the whole reference ``ref``."""
        n = self.n
        return {
            "kp": self.kp,
            "kd": self.kd,
            "y_ref": ref.ddq + self.kd * ref.dq + self.kp * ref.q,  # (rows, n): the reference part of y
            "fv": np.asarray(self.model.drives.viscous_friction, dtype=float),
            "inv_gear": 1.0 / self.gear,
            "y": np.zeros(n),  # work buffers, (B, n) once stacked
            "tmp": np.zeros(n),
            "tau_model": np.zeros(n),  # (names of the loop's own, such as tau or dt, are refused)
        }

    @staticmethod
    def prepare(p):
        p.y_rows = p.rows(p.y)  # row views for the per-simulation Pinocchio call, made once

    @staticmethod
    def law(p, k, x, out):
        """Motor torque of every simulation of the batch into ``out`` (B, n) at control step ``k``."""
        y, tmp, tau = p.y, p.tmp, p.tau_model
        np.multiply(p.kp, p.q, out=y)
        np.multiply(p.kd, p.dq, out=tmp)
        y += tmp
        np.subtract(p.y_ref[k], y, out=y)  # y = q̈_d + K_d ė + K_p e
        each_model(p, pin.rnea, tau, p.q_rows, p.dq_rows, p.y_rows)  # M̂ y + n̂, one call per simulation
        np.multiply(p.fv, p.dq, out=tmp)
        tmp += tau
        np.multiply(tmp, p.inv_gear, out=out)

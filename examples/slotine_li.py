"""A model-based controller written by a user: Slotine–Li (passivity-based) tracking, from the
controller author's guide (docs/controllers.md), on jointlab's model helpers.

With e = q_d − q (jointlab's sign: positive when the arm lags behind the reference) and Λ > 0,

    q̇_r = q̇_d + Λ e,    q̈_r = q̈_d + Λ ė,    s = q̇_r − q̇ = ė + Λ e
    tau   = M̂(q) q̈_r + Ĉ(q, q̇) q̇_r + ĝ(q) + F̂_v q̇_r + K_D s       (joint side [N·m])
    tau_m = K_r⁻¹ tau                                                (motor side: what the plant takes)

M̂ (with the rotor inertia K_r²·J_m), Ĉ (the Christoffel factorization, Ṁ̂ − 2Ĉ skew), ĝ and F̂_v
come from the controller's model (Pinocchio; the perturbed one under mismatch) through
:mod:`jointlab.control.model_helpers`. With an exact model V = ½ sᵀM s + eᵀΛK_D e decreases:
s → 0 and then e → 0 at rate Λ, without inverting M̂ and without the high-gain acceleration
feedback of computed torque.

Use it from an experiment file beside this one (``type = "slotine_li:SlotineLi"``,
``examples/slotine_li.toml``), in a sweep (``examples/slotine_li_sweep.toml``), or from Python::

    import jointlab
    from slotine_li import SlotineLi, SlotineLiGains
    exp = jointlab.load("tracking_mismatch", controllers=["fbl"])
    exp = jointlab.with_controller(exp, SlotineLi, SlotineLiGains(lam=40.0, kd=400.0))
    res = jointlab.run(exp, out="runs/api")
    res.summary()
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jointlab.control import Controller, Gains, per_joint
from jointlab.control.model_helpers import coriolis_times, gravity, mass_times, to_motor, viscous_friction


@dataclass(frozen=True)
class SlotineLiGains(Gains):
    """lam: Λ [1/s], the rate at which e decays once s = 0; kd: K_D [N·m·s/rad], joint side, the
    damping on s. Each one number or one per joint, > 0."""

    lam: float | tuple[float, ...] = 30.0
    kd: float | tuple[float, ...] = 300.0


class SlotineLi(Controller):
    """Slotine–Li passivity-based tracking on the controller's model (a user's, beside ``fbl``)."""

    name = "slotine_li"
    gains_type = SlotineLiGains
    internal_names = ("s",)  # logged as s1..sn [rad/s]: the sliding variable ė + Λe
    setup_keys = ("lam", "kd", "dqr", "ddqr", "tau_j", "tmp")

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)  # checks the gains' type and dt
        self.lam = per_joint(f"{self.name}.lam", gains.lam, self.n, strict=True)
        self.kd = per_joint(f"{self.name}.kd", gains.kd, self.n, strict=True)

    def setup(self, ref):
        """Gains and work buffers for one simulation; each (n,), (B, n) once stacked."""
        n = self.n
        return {"lam": self.lam, "kd": self.kd, "dqr": np.zeros(n), "ddqr": np.zeros(n),
                "tau_j": np.zeros(n), "tmp": np.zeros(n)}

    @staticmethod
    def prepare(p):
        p.dqr_rows, p.ddqr_rows = p.rows(p.dqr), p.rows(p.ddqr)  # row views for the model helpers, once

    @staticmethod
    def law(p, k, x, out):
        """Motor torque tau_m [N·m] of every simulation into ``out`` (B, n) at control step ``k``."""
        s, tau, tmp = p.internals["s"], p.tau_j, p.tmp
        e = np.subtract(p.qd[k], p.q, out=p.dqr)          # e = q_d − q (into dqr, overwritten next)
        np.subtract(p.dqd[k], p.dq, out=s)                # ė
        np.multiply(p.lam, s, out=p.ddqr)
        p.ddqr += p.ddqd[k]                               # q̈_r = q̈_d + Λ ė
        np.multiply(p.lam, e, out=tmp)
        s += tmp                                          # s = ė + Λ e
        np.add(p.dqd[k], tmp, out=p.dqr)                  # q̇_r = q̇_d + Λ e
        mass_times(p, p.q_rows, p.ddqr_rows, tau)         # M̂ q̈_r
        coriolis_times(p, p.q_rows, p.dq_rows, p.dqr_rows, tmp)
        tau += tmp                                        # + Ĉ(q, q̇) q̇_r
        gravity(p, p.q_rows, tmp)
        tau += tmp                                        # + ĝ
        viscous_friction(p, p.dqr, tmp)
        tau += tmp                                        # + F̂_v q̇_r
        np.multiply(p.kd, s, out=tmp)
        tau += tmp                                        # + K_D s
        to_motor(p, tau, out)                             # tau_m = tau / K_r

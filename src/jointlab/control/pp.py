"""Decentralized pole placement on the motor-side linear model (the report's eq. 11-19).

Each joint is seen from its motor as M_m q̈_m + F_m q̇_m = u, with M_m = J_m + K_r⁻¹ M̄ K_r⁻¹ and
F_m = K_r⁻¹ F_v K_r⁻¹ (see :mod:`jointlab.control.design`); everything else (coupling, Coriolis, gravity)
is the disturbance d of eq. 12. The state is x = (q_m, q̇_m) = (K_r q, K_r q̇), the gain K comes from
``control.place`` and the law is eq. 17, tau_m = K(x_d − x). With ``reference_scaling = "kref"``
the law is the report's Fig. 3 instead, tau_m = K_ref r − K x with r = K_r q_d and K_ref the gain
that makes the DC gain from r to q_m the identity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from jointlab import checks
from jointlab.control import design
from jointlab.control import kernels
from jointlab.control.base import Controller, Gains, affine_setup

DESIGNS = ("continuous", "discrete")
SCALINGS = ("state", "kref")
STRUCTURES = ("per_joint", "coupled")


def parse_poles(field: str, value: Any, count: int) -> np.ndarray:
    """Poles from a file: real numbers, or [re, im] pairs for complex ones [1/s]."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple, np.ndarray)):
        checks.refuse(field, f"a list of {count} poles [1/s]", value)
    out = []
    for i, p in enumerate(value):
        pair = isinstance(p, (list, tuple)) and len(p) == 2 and all(checks.is_number(x) for x in p)
        if not (pair or checks.is_number(p) or isinstance(p, (complex, np.complexfloating))):
            checks.refuse(f"{field}[{i}]", "a real pole or a [re, im] pair", p)
        out.append(complex(float(p[0]), float(p[1])) if pair else complex(p))
        if not (math.isfinite(out[-1].real) and math.isfinite(out[-1].imag)):
            checks.refuse(f"{field}[{i}]", "a finite pole", p)
    if len(out) != count:
        checks.refuse(field, f"{count} poles (2 per joint)", len(out))
    arr = np.asarray(out)
    return arr.real if np.all(arr.imag == 0) else arr


def check_choice(field: str, value: Any, choices: tuple[str, ...]) -> str:
    """``value``, one of ``choices`` (:func:`jointlab.checks.choice`)."""
    return checks.choice(field, value, choices)


@dataclass(frozen=True)
class PpGains(Gains):
    """poles: 2n closed-loop poles [1/s] (real, or [re, im] pairs); design: continuous | discrete
    (ZOH at the control step, poles mapped by z = exp(s·dt)); reference_scaling: state | kref;
    structure: per_joint (poles 2i, 2i+1 placed on joint i alone: a block-diagonal, truly
    decentralized K) | coupled (``control.place`` on the whole 2n-state model, as the report calls
    it, which may couple the joints through off-diagonal gains); feedforward: add the linear
    model's own reference torque M_m K_r q̈_d + F_m K_r q̇_d (not in the report's eq. 17 and 20,
    whose law only reacts to the error; off by default)."""

    poles: tuple[Any, ...] = (-13.0, -15.0, -11.0, -18.0)
    design: str = "continuous"
    reference_scaling: str = "state"
    structure: str = "per_joint"
    feedforward: bool = False


class PolePlacement(Controller):
    name = "pp"
    gains_type = PpGains
    per_row = ("ff",)
    setup_keys = ("G", "ff")
    kernel = kernels.affine  # ff[k] − G x

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)
        self.design_kind = check_choice(f"{self.name}.design", gains.design, DESIGNS)
        self.scaling = check_choice(f"{self.name}.reference_scaling", gains.reference_scaling, SCALINGS)
        self.m_bar = model.mean_link_inertia()
        self.linear = design.linear_model(model.drives, m_bar=self.m_bar)
        self.design = self._design(gains)
        self.K = np.asarray(self.design.K, dtype=float)
        self.K_ref = np.asarray(design.reference_gain(self.linear, self.K), dtype=float)
        self.feedforward = checks.flag(f"{self.name}.feedforward", gains.feedforward)
        # tau_m of the linear model along the reference: M_m K_r q̈_d + F_m K_r q̇_d (zero when off)
        on = 1.0 if self.feedforward else 0.0
        self.ff_acc = on * np.diag(self.linear.M_m) * self.gear
        self.ff_vel = on * np.diag(self.linear.F_m) * self.gear

    def _design(self, gains):
        poles = parse_poles(f"{self.name}.poles", gains.poles, 2 * self.n)
        structure = check_choice(f"{self.name}.structure", gains.structure, STRUCTURES)
        return design.place_poles(
            self.linear, poles, discrete=self.design_kind == "discrete", dt=self.dt, per_joint=structure == "per_joint"
        )

    def setup(self, ref):
        """tau_m = ff[k] − G x: K acts on the motor-side state (K_r q, K_r q̇), so G is K with its
        columns scaled by K_r, and ff holds K x_d (``state``) or K_ref K_r q_d (``kref``), plus the
        feedforward when on."""
        gear = self.gear
        if self.scaling == "state":
            ff = np.hstack([ref.q * gear, ref.dq * gear]) @ self.K.T
        else:
            ff = (ref.q * gear) @ self.K_ref.T
        if self.feedforward:
            ff = ff + ref.ddq * self.ff_acc + ref.dq * self.ff_vel
        return affine_setup(self.K * np.concatenate([gear, gear]), ff)

    @staticmethod
    def kernel_args(p):
        return p.G, p.ff

    def describe(self):
        out = super().describe()
        out.update(
            K=self.K.tolist(),
            feedforward=self.feedforward,
            K_ref=self.K_ref.tolist(),
            closed_loop_poles=[[float(p.real), float(p.imag)] for p in np.asarray(self.design.poles, complex)],
            design=self.design_kind,
            M_m=np.diag(self.linear.M_m).tolist(),
            F_m=np.diag(self.linear.F_m).tolist(),
            m_bar=np.asarray(self.m_bar).tolist(),
        )
        return out

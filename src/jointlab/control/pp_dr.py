"""Pole placement with disturbance rejection (the report's eq. 20): tau_m = K(x_d − x) + d̂.

The disturbance of eq. 12, d = K_r⁻¹[ΔM(q) q̈ + C(q, q̇)q̇ + g(q)], is estimated from the
controller's (Pinocchio) model. Friction stays in the linear model, so

    d̂ = K_r⁻¹[rnea(q, q̇, a) − M̄ a],

with M̄ the constant diagonal (links and rotors) the linear model keeps and ``a`` the acceleration
fed to it, chosen by the gain ``acceleration``:

* ``"reference"`` (the default): a = q̈_d, exact and known ahead. With an exact model and q → q_d
  it is the true acceleration, and the law becomes computed torque seen joint by joint; away from
  q_d, ΔM(q)(q̈ − q̈_d) is left to the feedback.
* ``"measured"`` (eq. 12 as printed): a = q̈ estimated from the measured q̇, the backward difference
  (q̇_k − q̇_{k−1})/dt (the mean acceleration over the last period, so half a period old) through a
  first-order low-pass of cutoff ``acceleration_cutoff_hz`` [Hz], discretized exactly at the control
  period: â_k = â_{k−1} + α[(q̇_k − q̇_{k−1})/dt − â_{k−1}], α = 1 − exp(−2π f_c dt). It starts at
  â = 0 on the first period. The torque of a period cannot use that period's acceleration (an
  algebraic loop), so this form always lags by at least half a period. The estimate closes a loop
  through the arm: the joint torque carries (M̂(q) − M̄) â, so each period scales â by
  1 − α(1 − λ), λ the eigenvalues of M(q)⁻¹(M̂(q) − M̄). That filter's loop alone is stable while
  α(1 − λ) < 2; on the report's 2R λ reaches −4.9 at q2 = 0 (exact model), −9.2 with its n_r = 0.5
  model, which would allow f_c up to 66 Hz and 35 Hz. The whole closed loop is tighter: rows 11 and
  12 of ``experiments/boundaries.toml`` (pp_dr_meas at q = 0, exact and mismatched, see
  docs/boundaries.md) put the cutoff's stability limit at 60.6 Hz and 19.6 Hz on the linear
  sampled-data model, bracketed on MuJoCo at 60.4-61.3 Hz and 19.2-19.5 Hz (on the exact model pp's
  velocity feedback adds to the filter's loop at the Nyquist frequency; on the mismatched one a slow
  mode near z = 1 crosses first). The default, 10 Hz, is a factor 2 below the mismatched limit, and
  its pole (63 1/s) lies above the loop's poles.

d̂ is logged as ``d1..dn`` (motor side, N·m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from jointlab import checks
from jointlab.control import kernels
from jointlab.control.base import affine, each_model
from jointlab.control.pp import PolePlacement, PpGains, check_choice

#: The accelerations d̂ may be computed with (see the module docstring).
ACCELERATIONS = ("reference", "measured")


@dataclass(frozen=True)
class PpDrGains(PpGains):
    """As pole placement, plus acceleration: reference | measured (the q̈ of eq. 12: q̈_d, or the
    low-passed backward difference of the measured q̇), acceleration_cutoff_hz [Hz] (that filter's
    cutoff; read only with ``measured``)."""

    acceleration: str = "reference"
    acceleration_cutoff_hz: float = 10.0


def check_acceleration(name: str, gains) -> tuple[str, float]:
    """The (acceleration, cutoff [Hz]) of ``gains``, checked; ConfigError naming the field."""
    kind = check_choice(f"{name}.acceleration", gains.acceleration, ACCELERATIONS)
    fc = checks.number(f"{name}.acceleration_cutoff_hz", gains.acceleration_cutoff_hz, gt=0,
                       expected="a cutoff > 0 Hz")
    return kind, fc


class PolePlacementDR(PolePlacement):
    name = "pp_dr"
    gains_type = PpDrGains
    internal_names = ("d",)
    per_row = ("ff", "inertial")
    setup_keys = PolePlacement.setup_keys + ("inv_gear", "inertial", "tau_model", "measured", "m_bar_gear", "alpha",
                                             "inv_dt", "dq_prev", "acc", "acc_used", "diff")

    def __init__(self, gains, model, *, dt):
        super().__init__(gains, model, dt=dt)
        #: the constant diagonal inertia the linear model keeps (links and rotors) [kg·m²]
        self.m_bar_total = self.m_bar + model.armature
        self.acceleration, self.cutoff_hz = check_acceleration(self.name, gains)
        #: the low-pass's weight on the newest difference, 1 − exp(−2π f_c dt)
        self.alpha = -math.expm1(-2.0 * math.pi * self.cutoff_hz * self.dt)

    def disturbance_setup(self, ref) -> dict:
        """The setup arrays of :func:`disturbance`: K_r⁻¹, the rows of K_r⁻¹ M̄ q̈_d [N·m], and the
        measured-acceleration filter: its flag, weights and state (previous q̇, estimate â)."""
        n = self.n
        return {"inv_gear": 1.0 / self.gear, "inertial": ref.ddq * self.m_bar_total / self.gear,
                "tau_model": np.zeros(n),
                "measured": np.array(self.acceleration == "measured"),
                "m_bar_gear": self.m_bar_total / self.gear,
                "alpha": np.full(n, self.alpha), "inv_dt": np.full(n, 1.0 / self.dt),
                "dq_prev": np.zeros(n), "acc": np.zeros(n), "acc_used": np.zeros(n), "diff": np.zeros(n)}

    def setup(self, ref):
        return {**super().setup(ref), **self.disturbance_setup(ref)}

    @staticmethod
    def prepare(p):
        prepare_disturbance(p)

    @staticmethod
    def law(p, k, x, out):
        affine_with_disturbance(p, k, x, out)

    def describe(self):
        out = super().describe()
        out.update(acceleration=self.acceleration, acceleration_cutoff_hz=self.cutoff_hz)
        return out


def prepare_disturbance(p) -> None:
    """``measured_all`` / ``measured_any``: the batch's acceleration choices as Python bools, and the
    row views of the acceleration buffer that Pinocchio reads."""
    p.measured_all, p.measured_any = bool(p.measured.all()), bool(p.measured.any())
    p.acc_rows = p.rows(p.acc_used)
    p.reject_mask = np.ones(p.size, dtype=bool)  # where d̂ is added (all, unless a ``reject`` flag says)


def measured_acceleration(p, k: int) -> np.ndarray:
    """Advance the filter of every simulation by one period and return â (B, n) [rad/s²]."""
    dq, prev, diff, acc = p.dq, p.dq_prev, p.diff, p.acc
    if k == 0:
        prev[:] = dq  # no previous sample: the first difference is zero
    np.subtract(dq, prev, out=diff)
    diff *= p.inv_dt
    diff -= acc
    diff *= p.alpha
    acc += diff
    prev[:] = dq
    return acc


def affine_with_disturbance(p, k: int, x: np.ndarray, out: np.ndarray) -> None:
    """out = ff[k] − G x + d̂ (d̂ added where ``p.reject_mask`` is set, logged in ``p.internals["d"]``)."""
    if p.measured_any:
        affine(p, k, x, out)
        add_measured_disturbance(p, k, out)
    else:  # q̈_d: the model call first, then the rest in one kernel
        each_model(p, pin.rnea, p.tau_model, p.q_rows, p.dq_rows, p.ddqd[k])
        kernels.affine_disturbance(k, x, out, p.G, p.ff, p.internals["d"], p.tau_model, p.inv_gear, p.inertial, p.reject_mask)


def add_measured_disturbance(p, k: int, out: np.ndarray) -> None:
    """d̂ of row k on the measured acceleration (the reference one for the simulations of a mixed
    batch that chose it) into ``p.internals["d"]`` (B, n) [N·m, motor side], added to ``out``
    where ``p.reject_mask`` is set (d̂ is zero elsewhere). The laws compute d̂ on q̈_d alone with
    their fused kernels (:func:`kernels.affine_disturbance`, :func:`kernels.sliding_disturbance`)."""
    a, m_a = p.acc_used, p.diff  # the acceleration fed to d̂ and K_r⁻¹ M̄ a
    a[:] = measured_acceleration(p, k)
    np.multiply(a, p.m_bar_gear, out=m_a)
    if not p.measured_all:  # a mixed batch: the others as in their own runs
        reference = ~p.measured
        a[reference] = p.ddqd[k][reference]
        m_a[reference] = p.inertial[k][reference]
    each_model(p, pin.rnea, p.tau_model, p.q_rows, p.dq_rows, p.acc_rows)
    kernels.disturbance_term(out, p.internals["d"], p.tau_model, p.inv_gear, m_a, p.reject_mask)


def prepare_rejection(p) -> None:
    """``reject_any``: whether any simulation of the batch adds d̂ (its model is not called
    otherwise), and what :func:`prepare_disturbance` makes, with the ``reject`` flags as its mask."""
    prepare_disturbance(p)
    p.reject_mask = np.ascontiguousarray(p.reject, dtype=bool).reshape(p.size)
    p.reject_any = bool(p.reject_mask.any())

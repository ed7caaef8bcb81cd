"""Model terms a law calls on (B, n) arrays: M̂(q)·v, Ĉ(q, q̇)·v, ĝ(q), F̂_v·v, inverse dynamics.

Each helper computes, for every live simulation i of a batch, one term of the controller's model
(``p.models[i]``: Pinocchio, the perturbed model under mismatch) and writes it into row i of
``out`` (B, n). The law never touches Pinocchio's ``data``: each helper goes through
:func:`~jointlab.control.base.each_model` (one Pinocchio call per live simulation; a call that
raises ends only its simulation, its row NaN and ``p.errors[i]`` saying why).

All terms are on the joint side, in SI: positions q [rad], velocities [rad/s], accelerations
[rad/s²], torques [N·m], inertia [kg·m²]. The model is the one the plant is built from:

* M̂(q) includes the reflected rotor inertia K_r²·J_m on its diagonal (Pinocchio's ``armature``);
* Ĉ(q, q̇) is Pinocchio's ``computeCoriolisMatrix``, the Christoffel factorization, so that
  Ṁ̂ = Ĉ + Ĉᵀ (Ṁ̂ − 2Ĉ is skew-symmetric: the property passivity-based laws rely on) and
  Ĉ(q, q̇)·q̇ is the Coriolis and centrifugal torque of ``rnea(q, q̇, 0) − ĝ(q)``;
* ĝ(q) is the gravity torque (``computeGeneralizedGravity``);
* F̂_v is the viscous joint friction [N·m·s/rad] the model believes in (``drives.viscous_friction``),
  which Pinocchio's own algorithms leave out.

A law converts the joint torque τ it computes to the motor torque the plant takes with
τ_m = τ / K_r (:func:`to_motor`).

Each argument array is a (B, n) array or the list of its B row views (``p.q_rows``, ``p.dq_rows``,
``p.rows(buffer)`` made once in ``prepare``: cheaper, no view per call). ``out`` is a (B, n) array
the helper overwrites (rows of stopped simulations are left as they are).

Example (a Slotine–Li law, joint side, e = q_d − q; see ``examples/slotine_li.py``)::

    mass_times(p, p.q_rows, p.ddqr_rows, p.tau_m_part)         # M̂(q) q̈_r
    coriolis_times(p, p.q_rows, p.dq_rows, p.dqr_rows, p.tmp)  # Ĉ(q, q̇) q̇_r
"""

from __future__ import annotations

import weakref
from typing import Sequence

import numpy as np
import pinocchio as pin

from jointlab.control.base import LawParams, each_model

__all__ = ["coriolis_times", "gravity", "inverse_dynamics", "mass_times", "to_motor", "viscous_friction"]

Rows = np.ndarray | Sequence[np.ndarray]

#: per-batch constants read from the models once (friction and gear ratios, (B, n)), by LawParams
_CONSTANTS: "weakref.WeakKeyDictionary[LawParams, dict[str, np.ndarray]]" = weakref.WeakKeyDictionary()


def _constants(p: LawParams) -> dict[str, np.ndarray]:
    found = _CONSTANTS.get(p)
    if found is None:
        found = {
            "fv": np.array([np.asarray(m.drives.viscous_friction, dtype=float) for m in p.models]).reshape(p.size, p.n),
            "inv_gear": np.array([1.0 / np.asarray(m.gear_ratios, dtype=float) for m in p.models]).reshape(p.size, p.n),
        }
        _CONSTANTS[p] = found
    return found


def _mv(model, data, q, v):
    return pin.crba(model, data, q) @ v  # crba fills the whole symmetric M from Python


def _cv(model, data, q, dq, v):
    return pin.computeCoriolisMatrix(model, data, q, dq) @ v


def mass_times(p: LawParams, q: Rows, v: Rows, out: np.ndarray) -> None:
    """out = M̂(q)·v [N·m] for every simulation: q [rad], v [rad/s²], each (B, n) or row views.

    M̂ includes the reflected rotor inertia K_r²·J_m (armature) on its diagonal.
    """
    each_model(p, _mv, out, q, v)


def coriolis_times(p: LawParams, q: Rows, dq: Rows, v: Rows, out: np.ndarray) -> None:
    """out = Ĉ(q, q̇)·v [N·m]: q [rad], q̇ [rad/s], v [rad/s], each (B, n) or row views.

    Ĉ is the Christoffel factorization (Ṁ̂ = Ĉ + Ĉᵀ); with v = q̇ it is the Coriolis and
    centrifugal torque.
    """
    each_model(p, _cv, out, q, dq, v)


def gravity(p: LawParams, q: Rows, out: np.ndarray) -> None:
    """out = ĝ(q) [N·m], the gravity torque at q [rad], (B, n) or row views."""
    each_model(p, pin.computeGeneralizedGravity, out, q)


def viscous_friction(p: LawParams, v: np.ndarray, out: np.ndarray) -> None:
    """out = F̂_v·v [N·m]: the model's viscous joint friction [N·m·s/rad] times v [rad/s], (B, n)
    arrays (each simulation its own F̂_v under mismatch)."""
    np.multiply(_constants(p)["fv"], v, out=out)


def inverse_dynamics(p: LawParams, q: Rows, dq: Rows, ddq: Rows, out: np.ndarray, *,
                     friction: bool = True) -> None:
    """out = M̂(q) q̈ + Ĉ(q, q̇) q̇ + ĝ(q) [+ F̂_v q̇] [N·m], the joint torque that gives q̈ [rad/s²]
    at (q [rad], q̇ [rad/s]): one ``pinocchio.rnea`` call per simulation, plus the viscous friction
    unless ``friction=False``. ``dq`` must be a (B, n) array when friction is added."""
    each_model(p, pin.rnea, out, q, dq, ddq)
    if friction:
        out += _constants(p)["fv"] * np.asarray(dq)


def to_motor(p: LawParams, tau: np.ndarray, out: np.ndarray) -> None:
    """out = τ / K_r: the motor torque τ_m [N·m] (what a law writes) from a joint torque τ [N·m],
    (B, n) arrays; each simulation's own gear ratios."""
    np.multiply(tau, _constants(p)["inv_gear"], out=out)

"""Compiled kernels of the built-in laws: each the one definition of its arithmetic, on (B, n) arrays.

A law runs once per control period, and on a 2R arm one period of MuJoCo costs about as much as
ten NumPy calls on arrays of two elements: the Python dispatch of each call, not the arithmetic,
dominates. Each kernel here does in one compiled call what a law would do in several NumPy ones.
They loop over the batch axis explicitly, row by row and in a fixed order, so a simulation's
torque does not depend on how many others share its batch (a batch member is bit-identical to its
single run). Compiled by Numba on first use and cached on disk beside this module (or in Numba's
user cache when that is not writable); ``error_model="numpy"``: a division by zero gives inf or
NaN, which the loop then reports, instead of raising.

Shapes: x (B, 2n) is the measured state (q [rad], q̇ [rad/s]); out (B, m) the result; per-row
arrays (rows, B, m) are indexed by the row k; constants are (B, ...).
"""

from __future__ import annotations

import numba

_jit = numba.njit(cache=True, error_model="numpy", boundscheck=False)


@_jit
def affine(k, x, out, G, ff):
    """out = ff[k] − G x: G (B, m, 2n), ff (rows, B, m)."""
    B, m = out.shape
    w = x.shape[1]
    for b in range(B):
        for i in range(m):
            s = 0.0
            for j in range(w):
                s += G[b, i, j] * x[b, j]
            out[b, i] = ff[k, b, i] - s


@_jit
def integrate_clamped(k, x, out, ki, integral, dt_qd, dt, limit, saturated, any_saturated):
    """PID's integral term and state: out += K_i ∫e dt, then ∫e dt += e·dt clamped to ±limit [rad·s].

    e·dt = dt_qd[k] − q·dt. Where the drive limited the previous period's torque (``saturated``,
    read only when ``any_saturated``) and e·dt has the sign of the command, the integral is held
    (conditional integration: no wind-up).
    """
    B, n = out.shape
    for b in range(B):
        for i in range(n):
            out[b, i] += ki[b, i] * integral[b, i]
            inc = dt_qd[k, b, i] - x[b, i] * dt
            if any_saturated and saturated[b, i] and inc * out[b, i] > 0.0:
                inc = 0.0
            v = integral[b, i] + inc
            lim = limit[b, i]
            if v > lim:
                v = lim
            elif v < -lim:
                v = -lim
            integral[b, i] = v


@_jit
def pid(k, x, out, G, ff, ki, integral, dt_qd, dt, limit, saturated, any_saturated):
    """PID: :func:`affine` (K_p, K_d and the reference), then :func:`integrate_clamped`."""
    affine(k, x, out, G, ff)
    integrate_clamped(k, x, out, ki, integral, dt_qd, dt, limit, saturated, any_saturated)


@_jit
def sliding_mode(k, x, out, G, ff, both, ks_phi, ks, s):
    """Pole placement plus the boundary-layer sliding term, from one product.

    both = ff[k] − G x holds (K(x_d − x), S) with S = γe + ė [rad/s]; out = K(x_d − x) + sat(K_s S/φ,
    ±K_s) [N·m, motor side]; S is copied into ``s`` (B, n) for the log.
    """
    affine(k, x, both, G, ff)
    B, n = out.shape
    for b in range(B):
        for i in range(n):
            S = both[b, n + i]
            s[b, i] = S
            r = S * ks_phi[b, i]
            lim = ks[b, i]
            if r > lim:
                r = lim
            elif r < -lim:
                r = -lim
            out[b, i] = both[b, i] + r


@_jit
def outer_loop(k, x, y, kp, kd, y_ref):
    """Computed torque's outer loop: y = q̈_d + K_d(q̇_d − q̇) + K_p(q_d − q) [rad/s²], as
    y_ref[k] − (K_p q + K_d q̇) with y_ref = q̈_d + K_d q̇_d + K_p q_d."""
    B, n = y.shape
    for b in range(B):
        for i in range(n):
            y[b, i] = y_ref[k, b, i] - (kp[b, i] * x[b, i] + kd[b, i] * x[b, n + i])


@_jit
def joint_to_motor(x, tau, fv, inv_gear, out):
    """out = K_r⁻¹(tau + F_v q̇) [N·m, motor side], tau (B, n) a joint torque from the model."""
    B, n = out.shape
    for b in range(B):
        for i in range(n):
            out[b, i] = (fv[b, i] * x[b, n + i] + tau[b, i]) * inv_gear[b, i]


@_jit
def add_scaled(out, a, scale):
    """out += a·scale (element-wise, (B, n)): a joint torque brought to the motor side."""
    B, n = out.shape
    for b in range(B):
        for i in range(n):
            out[b, i] += a[b, i] * scale[b, i]


@_jit
def disturbance_term(out, d, tau, inv_gear, known, reject):
    """d̂ = K_r⁻¹ tau − known [N·m, motor side] into ``d`` and added to ``out`` where ``reject`` (B,)
    is set; zero (and nothing added) elsewhere. tau (B, n) is the model's rnea(q, q̇, a), known
    (B, n) the part the linear model already carries (K_r⁻¹ M̄ a)."""
    B, n = out.shape
    for b in range(B):
        if reject[b]:
            for i in range(n):
                v = tau[b, i] * inv_gear[b, i] - known[b, i]
                d[b, i] = v
                out[b, i] += v
        else:
            for i in range(n):
                d[b, i] = 0.0


@_jit
def affine_disturbance(k, x, out, G, ff, d, tau, inv_gear, inertial, reject):
    """Pole placement with d̂ on the reference acceleration: :func:`affine`, then
    :func:`disturbance_term` with the known part ``inertial[k]`` = K_r⁻¹ M̄ q̈_d[k] (rows, B, n)."""
    affine(k, x, out, G, ff)
    disturbance_term(out, d, tau, inv_gear, inertial[k], reject)


@_jit
def sliding_disturbance(k, x, out, G, ff, both, ks_phi, ks, s, d, tau, inv_gear, inertial, reject):
    """Sliding mode with d̂ on the reference acceleration (eq. 23): :func:`sliding_mode`, then
    :func:`disturbance_term` with the known part ``inertial[k]``."""
    sliding_mode(k, x, out, G, ff, both, ks_phi, ks, s)
    disturbance_term(out, d, tau, inv_gear, inertial[k], reject)

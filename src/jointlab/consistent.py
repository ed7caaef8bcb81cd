"""Physically consistent standard parameters with given base parameters, for any serial arm.

Identification fixes only the base parameters β = B π (:class:`identify.BaseParameters`); every π
on the affine set {π : B π = β̂} gives the same M(q), C(q, q̇), g(q), armature and friction. To
write a controller model (a URDF) one must pick one π on it, and it must be a physical body per
link. The condition is linear-matrix in π (Wensing, Kim and Slotine, "Linear matrix inequalities
for physically consistent inertial parameter identification", IEEE RA-L 2017): the pseudo-inertia

    J = [[Σ, h], [hᵀ, m]],   Σ = ½ tr(I_o)·1 − I_o,   h = m·c,

with I_o the rotational inertia about the link frame's origin, is positive definite exactly when
the link has a positive mass and an inertia about its COM that is positive definite and meets the
triangle inequalities. Add armature I_a ≥ 0 and friction F_v ≥ 0 per joint.

:func:`consistent_parameters` parametrizes the affine set by its null space, π = π₀ + N z, π₀ the
point nearest to the prior model's π_p in a per-link scaled norm, and moves z only as far as needed:

    minimize_z  Σ_links Σ_k max(0, ε − λ_k(Ĵ_i(z)))²  +  Σ_j max(0, −I_a,j/s_a,j)²
                + α ‖S⁻¹(π(z) − π_p)‖²

(Ĵ_i the pseudo-inertia scaled by the prior link's mass and size so that its eigenvalues are of
order 1; L-BFGS-B with the analytic gradient dλ_k = v_kᵀ dĴ v_k). The result is accepted only if
every scaled eigenvalue is above :data:`MIN_EIGENVALUE` and B π reproduces β̂; otherwise a
:class:`ModelError` names the link and its smallest eigenvalue.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg
import scipy.optimize

from jointlab.errors import ModelError

#: Target margin ε on the scaled pseudo-inertia's eigenvalues (dimensionless).
MARGIN = 1e-3
#: Smallest scaled eigenvalue accepted in the result (dimensionless).
MIN_EIGENVALUE = 1e-6
#: Weight α of the distance to the prior (dimensionless; small: consistency first).
DISTANCE_WEIGHT = 1e-6
#: Smallest length scale of a link [m] used to scale its parameters.
MIN_LINK_SCALE = 0.05


def pseudo_inertia(pi_link: np.ndarray) -> np.ndarray:
    """The 4×4 pseudo-inertia [kg·m², kg·m, kg] of Pinocchio's 10 dynamic parameters
    [m, mc_x, mc_y, mc_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] (inertia about the frame origin)."""
    m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz = np.asarray(pi_link, float)
    I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    J[:3, 3] = J[3, :3] = (hx, hy, hz)
    J[3, 3] = m
    return J


def _pseudo_inertia_basis() -> np.ndarray:
    """E (10, 4, 4) with J = Σ_p π_p E_p."""
    return np.stack([pseudo_inertia(np.eye(10)[p]) for p in range(10)])


_E = _pseudo_inertia_basis()


@dataclass(frozen=True, eq=False)
class Consistent:
    """A physically consistent π and how it was found.

    Attributes:
        pi: standard parameters (12 n), Pinocchio's 10 per link, then armature, then friction.
        min_eigenvalues: smallest scaled pseudo-inertia eigenvalue per link (> 0: physical).
        distance: ‖S⁻¹(π − π_p)‖, the scaled distance to the prior.
        moved: whether the nearest point π₀ had to be moved to become physical.
        base_residual: max |B π − β̂| (≈ rounding).
    """

    pi: np.ndarray
    min_eigenvalues: np.ndarray
    distance: float
    moved: bool
    base_residual: float


def link_scales(pi_prior: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(S, D): per-parameter scales of the prior (kg, kg·m, kg·m², then armature, friction) and the
    (n, 4) diagonal that scales each link's pseudo-inertia to order 1."""
    S = np.empty(12 * n)
    D = np.empty((n, 4))
    for j in range(n):
        p = pi_prior[10 * j : 10 * j + 10]
        m = float(p[0])
        if not m > 0:
            raise ModelError(f"prior model: link {j + 1} has mass {m!r}; expected > 0")
        inertia = pin.Inertia.FromDynamicParameters(p)
        r = max(float(np.linalg.norm(inertia.lever)), float(np.sqrt(max(np.trace(inertia.inertia), 0.0) / m)), MIN_LINK_SCALE)
        S[10 * j] = m
        S[10 * j + 1 : 10 * j + 4] = m * r
        S[10 * j + 4 : 10 * j + 10] = m * r * r
        D[j] = (1.0 / (r * np.sqrt(m)),) * 3 + (1.0 / np.sqrt(m),)
    S[10 * n : 11 * n] = np.maximum(np.abs(pi_prior[10 * n : 11 * n]), 1e-6)
    S[11 * n :] = np.maximum(np.abs(pi_prior[11 * n :]), 1e-6)
    return S, D


def scaled_eigenvalues(pi: np.ndarray, D: np.ndarray) -> np.ndarray:
    """(n, 4) eigenvalues of each link's scaled pseudo-inertia D J D, ascending."""
    n = D.shape[0]
    return np.stack([np.linalg.eigvalsh(D[j][:, None] * pseudo_inertia(pi[10 * j : 10 * j + 10]) * D[j][None, :]) for j in range(n)])


def consistent_parameters(B: np.ndarray, beta: np.ndarray, pi_prior: np.ndarray) -> Consistent:
    """The physical π with B π = β nearest (in the sense of the module docstring) to ``pi_prior``.

    Args:
        B: (p, 12 n) base-parameter map (:attr:`identify.BaseParameters.matrix`).
        beta: (p,) identified base parameters.
        pi_prior: (12 n,) standard parameters of the model one started from (physical).

    Raises:
        ModelError: no physical π was found on the affine set (the link and its eigenvalue named),
            or an identified friction is negative (friction is a base parameter of its own).
    """
    B, beta, pi_prior = (np.asarray(a, float) for a in (B, beta, pi_prior))
    n = pi_prior.size // 12
    if pi_prior.size != 12 * n or B.shape != (beta.size, 12 * n):
        raise ModelError(f"consistent_parameters: B {B.shape}, beta {beta.shape} and prior {pi_prior.shape} do not fit together")
    S, D = link_scales(pi_prior, n)
    BS = B * S
    pi0 = pi_prior + S * np.linalg.lstsq(BS, beta - B @ pi_prior, rcond=None)[0]
    N = S[:, None] * scipy.linalg.null_space(BS)  # π = π0 + N z keeps B π = β
    arm = slice(10 * n, 11 * n)

    def objective(z):
        pi = pi0 + N @ z
        value, grad_pi = _penalty(pi, S, D)
        d = (pi - pi_prior) / S
        value += DISTANCE_WEIGHT * float(d @ d)
        grad_pi += DISTANCE_WEIGHT * 2.0 * d / S
        return value, N.T @ grad_pi

    z0 = np.zeros(N.shape[1])
    moved = bool(np.min(scaled_eigenvalues(pi0, D)) < MARGIN or np.min(pi0[arm]) < 0)
    z = z0
    if moved and N.shape[1]:
        res = scipy.optimize.minimize(objective, z0, jac=True, method="L-BFGS-B", options={"maxiter": 5000, "ftol": 1e-15, "gtol": 1e-12})
        z = res.x
    pi = pi0 + N @ z
    lam = _accept(pi, D, n)
    return Consistent(pi=pi, min_eigenvalues=lam, distance=float(np.linalg.norm((pi - pi_prior) / S)), moved=moved,
                      base_residual=float(np.max(np.abs(B @ pi - beta))))


def _penalty(pi: np.ndarray, S: np.ndarray, D: np.ndarray) -> tuple[float, np.ndarray]:
    """Σ max(0, ε − λ_k(Ĵ_i))² over links, plus the squared scaled negative parts of armature and
    friction; and its gradient with respect to π."""
    n = D.shape[0]
    grad_pi = np.zeros_like(pi)
    value = 0.0
    for j in range(n):
        Jh = D[j][:, None] * pseudo_inertia(pi[10 * j : 10 * j + 10]) * D[j][None, :]
        lam, V = np.linalg.eigh(Jh)
        short = np.maximum(MARGIN - lam, 0.0)
        value += float(np.sum(short**2))
        for k in np.flatnonzero(short > 0):
            v = D[j] * V[:, k]  # dλ/dπ_p = vᵀ D E_p D v
            grad_pi[10 * j : 10 * j + 10] += -2.0 * short[k] * np.einsum("i,pij,j->p", v, _E, v)
    drives = slice(10 * n, 12 * n)
    neg = np.minimum(pi[drives] / S[drives], 0.0)
    value += float(np.sum(neg**2))
    grad_pi[drives] += 2.0 * neg / S[drives]
    return value, grad_pi


def _accept(pi: np.ndarray, D: np.ndarray, n: int) -> np.ndarray:
    """The smallest scaled eigenvalue per link, after checking that π is physical (else ModelError);
    clips armature within rounding of 0 to 0, in place."""
    lam = scaled_eigenvalues(pi, D)[:, 0]
    worst = int(np.argmin(lam))
    if lam[worst] < MIN_EIGENVALUE:
        raise ModelError(
            f"calibration: no physically consistent model has the identified base parameters; link {worst + 1}'s "
            f"scaled pseudo-inertia keeps an eigenvalue of {lam[worst]:.3g} (expected > {MIN_EIGENVALUE:g}); the "
            "estimate is likely corrupted (noise, an unmodelled effect, or wrong kinematics)"
        )
    friction = pi[11 * n :]
    if np.min(friction) < 0:
        j = int(np.argmin(friction))
        raise ModelError(f"calibration: joint {j + 1}'s identified viscous friction is {friction[j]:.3g} N·m·s/rad < 0; "
                         "expected >= 0 (noisy or biased data)")
    arm = slice(10 * n, 11 * n)
    pi[arm] = np.maximum(pi[arm], 0.0)  # within rounding of 0 at most
    return lam


#: Penalty weights tried in turn by :func:`consistent_fit` until the fit is physical.
FIT_PENALTIES = (1e-2, 1.0, 1e2, 1e4, 1e6, 1e8)


def consistent_fit(W1: np.ndarray, tau: np.ndarray, B: np.ndarray, pi_prior: np.ndarray) -> Consistent:
    """Least squares with the physical-consistency constraint, for data whose plain estimate has no
    physical realization (noise, quantization).

    Minimizes over π, in the prior's scaled coordinates π = π_p + S y,

        ‖W₁ B π − τ‖² / ‖τ‖²  +  μ·(consistency penalty of the module docstring)  +  α ‖y‖²,

    raising μ through :data:`FIT_PENALTIES` (L-BFGS-B, warm started) until every link is physical.
    ``W1`` is the data's base regressor (rows: samples × joints) and ``tau`` the stacked torques
    [N·m]. The returned ``base_residual`` is the RMS torque residual [N·m] of the fit.

    Raises:
        ModelError: still not physical at the largest penalty.
    """
    W1, tau, B, pi_prior = (np.asarray(a, float) for a in (W1, tau, B, pi_prior))
    n = pi_prior.size // 12
    S, D = link_scales(pi_prior, n)
    A = W1 @ (B * S)
    r = tau - W1 @ (B @ pi_prior)
    norm = max(float(tau @ tau), 1e-300)
    H, g, c = A.T @ A / norm, A.T @ r / norm, float(r @ r) / norm
    y = np.linalg.lstsq(A, r, rcond=None)[0]

    for mu in FIT_PENALTIES:
        def objective(y, mu=mu):
            pi = pi_prior + S * y
            value, grad_pi = _penalty(pi, S, D)
            Hy = H @ y
            fit = float(y @ Hy - 2.0 * g @ y + c)
            return fit + mu * value + DISTANCE_WEIGHT * float(y @ y), 2.0 * (Hy - g) + mu * S * grad_pi + 2.0 * DISTANCE_WEIGHT * y

        y = scipy.optimize.minimize(objective, y, jac=True, method="L-BFGS-B", options={"maxiter": 20000, "ftol": 1e-15, "gtol": 1e-12}).x
        pi = pi_prior + S * y
        if scaled_eigenvalues(pi, D)[:, 0].min() >= MIN_EIGENVALUE and pi[11 * n :].min() >= 0:
            break
    lam = _accept(pi, D, n)
    residual = float(np.sqrt(np.mean((W1 @ (B @ pi) - tau) ** 2)))
    return Consistent(pi=pi, min_eigenvalues=lam, distance=float(np.linalg.norm((pi - pi_prior) / S)), moved=True,
                      base_residual=residual)

"""Three witnesses of the same arm dynamics: MuJoCo (the plant), Pinocchio (the controller's model)
and, for a 2R arm, the corrected analytic model of :mod:`jointlab.arm.analytic`.

:func:`cross_check` draws random states and compares, joint side and in SI:

==========  =====================================================================================
quantity    MuJoCo / Pinocchio / analytic
==========  =====================================================================================
M           ``mj_fullM`` / ``pin.crba`` (armature set) / :func:`analytic.mass_matrix` [kg·m²]
C(q,dq)dq   ``qfrc_bias`` at (q, q̇) minus ``qfrc_bias`` at (q, 0) / ``nonLinearEffects`` minus
            ``computeGeneralizedGravity`` / :func:`analytic.coriolis` [N·m]
g           ``qfrc_bias`` at (q, 0) / ``computeGeneralizedGravity`` / :func:`analytic.gravity` [N·m]
F_v dq      ``-qfrc_passive`` / :meth:`ControllerModel.friction` / :func:`analytic.friction` [N·m]
gear        ``qfrc_actuator`` for a random ``ctrl`` / K_r·ctrl with K_r read back from the
            controller's URDF transmission / K_r·ctrl from the parameters [N·m]
==========  =====================================================================================

A row passes when ``max |a − b| <= REL_TOL · max(1, scale)``, scale being the largest magnitude of
either side over all states.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from jointlab.arm import analytic
from jointlab.errors import ConfigError
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.arm.params import ArmParams
from jointlab.plant.mujoco_plant import Plant
from jointlab.arm.urdf import params_from_urdf

#: Relative tolerance of every comparison (scaled by max(1, magnitude)).
REL_TOL = 1e-9
#: Range of the random joint positions [rad] and velocities [rad/s].
Q_RANGE = np.pi
DQ_RANGE = 10.0
#: Range of the random motor torques of the gear check [N·m].
CTRL_RANGE = 50.0

QUANTITIES = ("M", "C(q,dq)dq", "g", "F_v dq", "gear")


@dataclass(frozen=True)
class CheckRow:
    """One comparison of one quantity between two witnesses, over all drawn states.

    Attributes:
        arm: label of the arm (e.g. "nominal", "perturbed").
        quantity: one of :data:`QUANTITIES`.
        engines: the pair compared, e.g. "mujoco-pinocchio".
        max_abs_diff: largest absolute element-wise difference over the states [unit of quantity].
        scale: largest magnitude of either side over the states [unit of quantity].
        tolerance: REL_TOL · max(1, scale).
        passed: max_abs_diff <= tolerance.
    """

    arm: str
    quantity: str
    engines: str
    max_abs_diff: float
    scale: float
    tolerance: float
    passed: bool


def _labelled(arms) -> list[tuple[str, ArmParams]]:
    if isinstance(arms, ArmParams):
        return [("nominal" if arms == ArmParams() else "arm", arms)]
    if isinstance(arms, Mapping):
        items = list(arms.items())
    elif isinstance(arms, Iterable):
        items = []
        for i, a in enumerate(arms):
            if isinstance(a, tuple) and len(a) == 2 and isinstance(a[1], ArmParams):
                items.append((str(a[0]), a[1]))
            else:
                items.append(("nominal" if a == ArmParams() else f"arm{i}", a))
    else:
        raise ConfigError(f"arms: expected an ArmParams, a sequence or a mapping of them, got {arms!r}")
    if not items:
        raise ConfigError("arms: expected at least one ArmParams, got none")
    for label, a in items:
        if not isinstance(a, ArmParams):
            raise ConfigError(f"arms[{label!r}]: expected an ArmParams, got {type(a).__name__}")
    return items


def cross_check(arms, *, states: int, seed: int) -> list[CheckRow]:
    """Compare MuJoCo, Pinocchio and (n == 2) the analytic model on ``states`` random states per arm.

    ``arms``: one :class:`ArmParams`, a sequence of them (or of ``(label, params)`` pairs), or a
    mapping label -> params. Unlabelled arms are called "nominal" when equal to ``ArmParams()``,
    else "arm<i>". Each arm draws its states from its own ``numpy.random.default_rng(seed)``:
    q ~ U[-pi, pi], q̇ ~ U[-10, 10] rad/s, ctrl ~ U[-50, 50] N·m.
    """
    from jointlab.schema.core import Count, Seed, validate_value

    states, seed = validate_value(Count, states, where="states"), validate_value(Seed, seed, where="seed")
    rows: list[CheckRow] = []
    for label, params in _labelled(arms):
        plant = Plant.from_params(params)
        cm = ControllerModel.from_params(params)
        rows += check_arm(label, params, plant, cm, states=int(states), seed=int(seed))
    return rows


def _row(arm: str, quantity: str, engines: str, a: np.ndarray, b: np.ndarray) -> CheckRow:
    diff = float(np.max(np.abs(a - b)))
    scale = float(max(np.max(np.abs(a)), np.max(np.abs(b))))
    tol = REL_TOL * max(1.0, scale)
    return CheckRow(arm, quantity, engines, diff, scale, tol, bool(diff <= tol))


def check_arm(
    label: str, params: ArmParams, plant: Plant, cm: ControllerModel, *, states: int, seed: int
) -> list[CheckRow]:
    """The rows of one arm, with the plant and controller model given (they may differ from
    ``params``, which feeds the analytic model and the K_r·ctrl side; tests use that to see a check
    fail)."""
    n = params.n
    if plant.n != n or cm.n != n:
        raise ConfigError(f"{label}: plant has {plant.n} joints, model {cm.n}, parameters {n}")
    rng = np.random.default_rng(seed)
    qs = rng.uniform(-Q_RANGE, Q_RANGE, (states, n))
    dqs = rng.uniform(-DQ_RANGE, DQ_RANGE, (states, n))
    ctrls = rng.uniform(-CTRL_RANGE, CTRL_RANGE, (states, n))

    m, d = plant.model, plant.data
    pm, pd = cm.model, cm.data
    out = {k: np.empty((3, states, n, n) if k == "M" else (3, states, n)) for k in QUANTITIES}
    mj_m = np.zeros((n, n))
    zero = np.zeros(n)
    pin_gear = np.asarray(params_from_urdf(cm.urdf).gear_ratios)
    for k in range(states):
        q, dq, ctrl = qs[k], dqs[k], ctrls[k]
        # MuJoCo: gravity at rest, then the full state with ctrl.
        d.qpos[:] = q
        d.qvel[:] = 0.0
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        g_mj = d.qfrc_bias.copy()
        mujoco.mj_fullM(m, d, mj_m)
        out["M"][0, k] = mj_m
        d.qvel[:] = dq
        d.ctrl[:] = ctrl
        mujoco.mj_forward(m, d)
        out["C(q,dq)dq"][0, k] = d.qfrc_bias - g_mj
        out["g"][0, k] = g_mj
        out["F_v dq"][0, k] = -d.qfrc_passive
        out["gear"][0, k] = d.qfrc_actuator
        # Pinocchio.
        out["M"][1, k] = pin.crba(pm, pd, q)
        g_pin = pin.computeGeneralizedGravity(pm, pd, q)
        out["g"][1, k] = g_pin
        out["C(q,dq)dq"][1, k] = pin.nonLinearEffects(pm, pd, q, dq) - g_pin
    out["F_v dq"][1] = cm.friction(dqs)
    out["gear"][1] = pin_gear * ctrls
    pairs = [(0, 1, "mujoco-pinocchio")]
    if n == 2:
        out["M"][2] = analytic.mass_matrix(params, qs)
        out["C(q,dq)dq"][2] = analytic.coriolis(params, qs, dqs)
        out["g"][2] = analytic.gravity(params, qs)
        out["F_v dq"][2] = analytic.friction(params, dqs)
        out["gear"][2] = np.asarray(params.gear_ratios) * ctrls
        pairs += [(0, 2, "mujoco-analytic"), (1, 2, "pinocchio-analytic")]
    d.ctrl[:] = zero
    rows = []
    for quantity in QUANTITIES:
        for i, j, engines in pairs:
            rows.append(_row(label, quantity, engines, out[quantity][i], out[quantity][j]))
    return rows


def format_table(rows: Iterable[CheckRow]) -> str:
    """An aligned text table of ``rows``: arm, quantity, engines, max |diff|, tolerance, ok."""
    header = ("arm", "quantity", "engines", "max |diff|", "tolerance", "ok")
    body = [
        (r.arm, r.quantity, r.engines, f"{r.max_abs_diff:.3e}", f"{r.tolerance:.3e}", "yes" if r.passed else "NO")
        for r in rows
    ]
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(header)]
    right = {3, 4}

    def line(cells) -> str:
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    lines = [line(header), line(["-" * w for w in widths])] + [line(b) for b in body]
    return "\n".join(lines) + "\n"

"""How the plant integrates a control period: the ``[plant]`` table of experiment and sweep files.

The controller runs every ``control_period`` [s] (the report's 1 ms) and its torque is held over
the period; MuJoCo integrates that period in ``substeps`` physics steps of control_period/substeps
with ``integrator``. The default, MuJoCo's ``RK4`` in 2 substeps of 0.5 ms, is the cheapest setting
whose error stays below :data:`CONVERGENCE_BOUND` on every shipped experiment, 2R and 7R, every
controller: measured 8.9e-7 rad at most (regulation_mismatch/fbl; RK4 in 1 step: 1.5e-5 rad, Euler
at 1 ms: 0.18 rad) for about 7 Euler steps' cost (``jointlab check --convergence`` measures the
ladder; ``tests/test_convergence.py`` holds the bound against a finer, independent integration).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Mapping

import mujoco

from jointlab.errors import ConfigError
from jointlab.schema.sections import PLANT_KEYS

#: MuJoCo's integrators by the names the files use.
INTEGRATORS = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
}

#: The largest |Δq| [rad] over a run that the default integration may differ from a converged one.
CONVERGENCE_BOUND = 1e-6

#: The report's control period [s].
CONTROL_PERIOD = 1e-3

#: The default integration of one control period: RK4 in 2 substeps (see the module docstring).
DEFAULT_INTEGRATOR = "RK4"
DEFAULT_SUBSTEPS = 2

#: Most physics substeps one control period may take.
MAX_SUBSTEPS = 10_000

#: How the controller may get joint velocity.
VELOCITY_SOURCES = ("exact", "difference")

#: Keys of the ``[plant]`` table: the integration, then what a real arm adds (issue "realism ladder");
#: their types and bounds are the schema's (:class:`jointlab.schema.sections.Plant`).
KEYS = PLANT_KEYS


@dataclass(frozen=True)
class Payload:
    """A point mass the controller's model does not know, at ``offset`` [m] from the tip, in the
    tip's frame (the last link's)."""

    mass: float
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def from_mapping(cls, table: Any, *, where: str = "plant.payload") -> "Payload":
        """The payload of a ``[plant.payload]`` table (the schema's :class:`~jointlab.schema.sections.Payload`)."""
        from jointlab.schema.core import validate
        from jointlab.schema.sections import Payload as PayloadTable

        checked = validate(PayloadTable, table, where=where)
        return cls(checked.mass, tuple(checked.offset))


@dataclass(frozen=True)
class PlantOptions:
    """The plant as a real arm has it: its integration, and what the ideal twin leaves out.

    Every realism field is off by default (the ideal plant). Per-joint fields take one number for
    every joint or one per joint.

    Attributes:
        control_period: the controller's period [s]; its torque is held over it.
        integrator: one of :data:`INTEGRATORS` ("Euler", "implicit", "implicitfast", "RK4").
        substeps: physics steps per control period (>= 1); each is control_period/substeps [s].
        torque_limit: motor-side peak torque [N·m] per joint (the command is clamped to it).
        speed_limit: motor no-load speed [rad/s]: the torque available in the direction of motion
            falls linearly to zero at it (a DC motor's torque-speed line); needs ``torque_limit``.
        encoder_counts: counts per motor revolution: the joint reads in steps of 2π/(counts·K_r).
        position_noise: Gaussian noise on the measured joint position [rad], from ``seed``.
        seed: the seed of the measurement noise.
        velocity: "exact" (the plant's q̇) or "difference" (backward difference of the measured
            position, low-passed at ``velocity_cutoff_hz`` [Hz] when given).
        delay_periods: the torque computed from the sample at t_k is applied from t_(k+delay).
        coulomb: joint-side dry friction [N·m] (MuJoCo ``frictionloss``, held by no-slip iterations).
        joint_stiffness, joint_damping: an elastic transmission [N·m/rad], [N·m·s/rad]: the rotor
            becomes its own degree of freedom (inertia J_m·K_r² seen from the joint), coupled to the
            link by the spring and damper; the motor drives the rotor and the encoder reads it.
        payload: a point mass at the tip that the controller's model does not know.
    """

    control_period: float = CONTROL_PERIOD
    integrator: str = DEFAULT_INTEGRATOR
    substeps: int = DEFAULT_SUBSTEPS
    torque_limit: tuple[float, ...] | None = None
    speed_limit: tuple[float, ...] | None = None
    encoder_counts: tuple[float, ...] | None = None
    position_noise: float = 0.0
    seed: int = 0
    velocity: str = "exact"
    velocity_cutoff_hz: float | None = None
    delay_periods: int = 0
    coulomb: tuple[float, ...] | None = None
    joint_stiffness: tuple[float, ...] | None = None
    joint_damping: tuple[float, ...] | None = None
    payload: Payload | None = None

    def __post_init__(self) -> None:
        # every field through the one schema of the [plant] table (bounds, types, relations)
        from jointlab.schema.core import validate
        from jointlab.schema.sections import Plant

        values = {k: getattr(self, k) for k in KEYS}
        if isinstance(self.payload, Payload):
            values["payload"] = {"mass": self.payload.mass, "offset": list(self.payload.offset)}
        checked = validate(Plant, {k: v for k, v in values.items() if v is not None}, where="plant")
        for key in KEYS:
            value = getattr(checked, key)
            if key == "payload" and value is not None:
                value = Payload(value.mass, tuple(value.offset))
            object.__setattr__(self, key, value)

    @property
    def ideal_sensing(self) -> bool:
        """Whether the controller reads the exact joint state."""
        return self.encoder_counts is None and self.position_noise == 0 and self.velocity == "exact"

    @property
    def ideal_actuation(self) -> bool:
        """Whether the plant receives the commanded torque, at once and unbounded."""
        return self.torque_limit is None and self.delay_periods == 0

    @property
    def elastic(self) -> bool:
        """Whether the transmission is elastic (a rotor degree of freedom per joint)."""
        return self.joint_stiffness is not None

    def per_joint(self, name: str, n: int, *, where: str = "plant") -> "np.ndarray | None":
        """Field ``name`` as an (n,) array, or None when off; ConfigError naming ``<where>.<name>``
        when its length is not 1 or n."""
        import numpy as np

        value = getattr(self, name)
        if value is None:
            return None
        if len(value) not in (1, n):
            raise ConfigError(f"{where}.{name}: expected one number or {n} (one per joint), got {len(value)}: {list(value)}")
        return np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()

    @property
    def physics_step(self) -> float:
        """MuJoCo's timestep [s]: control_period / substeps."""
        return self.control_period / self.substeps

    @classmethod
    def from_mapping(cls, table: Mapping[str, Any], *, where: str = "plant") -> "PlantOptions":
        """The options of a ``[plant]`` table; unknown keys are refused with the known ones."""
        from jointlab.schema.core import validate
        from jointlab.schema.sections import Plant

        checked = validate(Plant, table, where=where)
        return cls(**{k: getattr(checked, k) for k in checked.given()})

    def apply(self, spec: mujoco.MjSpec) -> None:
        """Set the physics step and the integrator on a model's spec."""
        spec.option.timestep = self.physics_step
        spec.option.integrator = INTEGRATORS[self.integrator]

    def to_dict(self) -> dict[str, Any]:
        """For run metadata: every field (lists for tuples) and the physics step [s]."""
        out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}
        if self.payload is not None:
            out["payload"] = {"mass": self.payload.mass, "offset": list(self.payload.offset)}
        return {**out, "physics_step": self.physics_step}

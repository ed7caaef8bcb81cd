"""Parameters of a planar serial arm, and the report's model-mismatch perturbation (eq. 28-29).

Units are SI throughout: kg, m, kg·m², N·m·s/rad, m/s². The arm is a chain of ``n`` links moving
in a vertical plane; link ``i`` is a rod of length ``lengths[i]`` whose centre of mass lies on the
link's axis at ``com_offsets[i]`` from its proximal joint, and joint ``i`` is driven by a motor
through a gear of ratio ``gear_ratios[i]`` (K_r): ``q_m = K_r q`` and ``tau = K_r tau_m``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal, Mapping

import numpy as np

from jointlab import checks
from jointlab.errors import ConfigError

#: Moment of inertia about a link's own long axis, as a fraction of the transverse one. It plays
#: no part in planar motion (no joint turns a link about its long axis) but MuJoCo and Pinocchio
#: both need a full, positive-definite inertia; the same value goes to both engines.
AXIAL_INERTIA_RATIO = 1e-3

#: Default rotor inertia J_m [kg·m²]. The report names J_m in its glossary but gives no value. The
#: arm needs up to g·(m1 d1 + m2 l1) ≈ 147 N·m at joint 1 to hold itself horizontal, i.e. about
#: 37 N·m at the motor through K_r = 4; brushless servo motors of that continuous-torque class
#: (e.g. 1FK7-/AKM-size frames) have rotor inertias of 0.5e-2 to 2e-2 kg·m². We take 1e-2 kg·m²:
#: reflected to the joint it is K_r²·J_m = 0.16 kg·m², small beside the links' 16.7 kg·m² at
#: K_r = 4, and dominant at K_r = 100 (100 kg·m² vs 1.7e-3 kg·m² of link inertia seen at the motor
#: per unit gear²) -- which is what makes the report's "higher K_r linearizes" trade-off visible.
DEFAULT_ROTOR_INERTIA = 1e-2

STANDARD_GRAVITY = 9.81

#: Sane ranges of an arm's numbers: (smallest, largest) and unit. The floors keep every body above
#: MuJoCo's minimum mass and inertia (mjMINVAL = 1e-15, which the axial inertia
#: AXIAL_INERTIA_RATIO·I must clear) and every link longer than the distance below which MuJoCo
#: calls a geom's ``fromto`` points coincident; the ceilings keep the products the models form
#: (m·l², K_r²·J_m, m·g·l, ...) finite. Outside them MuJoCo or Pinocchio refuse the model, or
#: its numbers overflow.
LIMITS: dict[str, tuple[float, float, str]] = {
    "masses": (1e-6, 1e9, "kg"),
    "lengths": (1e-4, 1e4, "m"),
    "inertias": (1e-11, 1e15, "kg·m²"),
    "gear_ratios": (1e-6, 1e6, ""),
    "viscous_friction": (0.0, 1e12, "N·m·s/rad"),
    "rotor_inertias": (0.0, 1e6, "kg·m²"),
    "gravity": (0.0, 1e9, "m/s²"),
}


def _joint_values(name: str, value: Any, n: int | None, *, gt: float | None = None, ge: float | None = None,
                  expected: str | None = None, empty: str = "at least one joint") -> tuple[float, ...]:
    """``value`` as finite floats, one per joint (``n`` of them when given; a Python or NumPy number
    each, not a bool), each ``> gt`` / ``>= ge`` (``expected`` saying so) and within :data:`LIMITS`
    (outside them the models refuse or overflow); ConfigError naming ``name[i]`` otherwise."""
    out = checks.vector(name, value, n, empty=empty)
    lo, hi, unit = LIMITS.get(name, (-math.inf, math.inf, ""))
    for i, v in enumerate(out):
        if gt is not None or ge is not None:
            checks.number(f"{name}[{i}]", v, gt=gt, ge=ge, expected=expected)
        checks.number(f"{name}[{i}]", v, ge=lo, le=hi, expected=f"a value from {lo:g} to {hi:g}{' ' + unit if unit else ''} "
                      "(outside it the models refuse or overflow)")
    return out


#: Most links a planar arm may have: MuJoCo's XML reader nests at most a few hundred elements
#: (each link is a body inside its parent), and a chain that long is no longer a study of control.
MAX_JOINTS = 100


def slender_rod_inertia(mass: float, length: float) -> float:
    """Moment of inertia of a slender rod about its centre, transverse to it: m·l²/12 [kg·m²]."""
    return mass * length**2 / 12.0


@dataclass(frozen=True)
class DriveParams:
    """The joint drives of any arm, planar or not: what the decentralized design needs.

    Attributes:
        gear_ratios: K_r per joint (> 0).
        viscous_friction: F_v per joint, joint side [N·m·s/rad] (>= 0).
        rotor_inertias: J_m per joint, motor side [kg·m²] (>= 0).
    """

    gear_ratios: tuple[float, ...]
    viscous_friction: tuple[float, ...]
    rotor_inertias: tuple[float, ...]

    def __post_init__(self) -> None:
        gears = _joint_values("gear_ratios", self.gear_ratios, None, gt=0, expected="K_r > 0")
        n = len(gears)
        friction = _joint_values("viscous_friction", self.viscous_friction, n, ge=0, expected="F_v >= 0 N·m·s/rad")
        rotors = _joint_values("rotor_inertias", self.rotor_inertias, n, ge=0, expected="J_m >= 0 kg·m²")
        object.__setattr__(self, "gear_ratios", gears)
        object.__setattr__(self, "viscous_friction", friction)
        object.__setattr__(self, "rotor_inertias", rotors)

    @property
    def n(self) -> int:
        return len(self.gear_ratios)

    @property
    def armature(self) -> np.ndarray:
        """Reflected rotor inertia K_r²·J_m per joint, on the joint side [kg·m²]."""
        return np.asarray(self.gear_ratios) ** 2 * np.asarray(self.rotor_inertias)


@dataclass(frozen=True)
class ArmParams:
    """A planar n-link arm with geared joint drives. Defaults: the report's Table 1, in SI.

    Attributes:
        masses: link masses m [kg].
        lengths: link lengths l, joint to joint [m].
        com_offsets: distance d of each link's COM from its proximal joint, along the link [m];
            must lie within the link, 0 <= d <= l.
        inertias: each link's moment of inertia about its COM, about the joint axis [kg·m²];
            ``None`` gives slender rods, m·l²/12 (the report's appendix, corrected).
        gear_ratios: K_r, one per joint (dimensionless, > 0).
        viscous_friction: F_v on the joint side [N·m·s/rad], >= 0.
        rotor_inertias: J_m, motor rotor inertia on the motor side [kg·m²], >= 0;
            see :data:`DEFAULT_ROTOR_INERTIA` for the default.
        gravity: magnitude of gravity, acting along -z of the vertical plane [m/s²], >= 0.
    """

    masses: tuple[float, ...] = (10.0, 10.0)
    lengths: tuple[float, ...] = (1.0, 1.0)
    com_offsets: tuple[float, ...] = (0.5, 0.5)
    inertias: tuple[float, ...] | None = None
    gear_ratios: tuple[float, ...] = (4.0, 4.0)
    viscous_friction: tuple[float, ...] = (1.0, 1.0)
    rotor_inertias: tuple[float, ...] | None = None
    gravity: float = STANDARD_GRAVITY

    def __post_init__(self) -> None:
        if not isinstance(self.masses, (str, bytes)) and hasattr(self.masses, "__len__") and len(self.masses) > MAX_JOINTS:
            checks.refuse("masses", f"at most {MAX_JOINTS} links (MuJoCo's XML nests one body per link)",
                          len(self.masses))
        masses = _joint_values("masses", self.masses, None, gt=0, expected="a mass > 0 kg", empty="at least one link")
        n = len(masses)
        lengths = _joint_values("lengths", self.lengths, n, gt=0, expected="a length > 0 m")
        com = checks.vector("com_offsets", self.com_offsets, n)
        for i, (d, length) in enumerate(zip(com, lengths)):
            checks.number(f"com_offsets[{i}]", d, ge=0.0, le=length,
                          expected=f"the COM within the link, 0 <= d <= {length!r} m")
        if self.inertias is None:
            inertias = tuple(slender_rod_inertia(m, length) for m, length in zip(masses, lengths))
            lo = LIMITS["inertias"][0]
            for i, inertia in enumerate(inertias):
                if inertia < lo:
                    raise ConfigError(f"masses[{i}], lengths[{i}]: the link's inertia m·l²/12 = {inertia:.3g} kg·m² is "
                                      f"below the {lo:g} kg·m² MuJoCo needs; expected a heavier or longer link")
        else:
            inertias = _joint_values("inertias", self.inertias, n, gt=0, expected="an inertia > 0 kg·m²")
        rotors = (DEFAULT_ROTOR_INERTIA,) * n if self.rotor_inertias is None else self.rotor_inertias
        drives = DriveParams(  # the drives' own checks (signs, ranges), after the per-joint counts here
            checks.vector("gear_ratios", self.gear_ratios, n),
            checks.vector("viscous_friction", self.viscous_friction, n),
            checks.vector("rotor_inertias", rotors, n),
        )
        gears, friction, rotors = drives.gear_ratios, drives.viscous_friction, drives.rotor_inertias
        gravity = checks.number("gravity", self.gravity, ge=0, expected="a finite magnitude >= 0 m/s²")
        checks.number("gravity", gravity, le=LIMITS["gravity"][1], expected=f"at most {LIMITS['gravity'][1]:g} m/s²")
        for name, value in (
            ("masses", masses),
            ("lengths", lengths),
            ("com_offsets", com),
            ("inertias", inertias),
            ("gear_ratios", gears),
            ("viscous_friction", friction),
            ("rotor_inertias", rotors),
            ("gravity", gravity),
        ):
            object.__setattr__(self, name, value)

    # ----------------------------------------------------------------------------------------
    @classmethod
    def planar(cls, n: int, **overrides: Any) -> "ArmParams":
        """An n-link chain of the report's links (10 kg, 1 m, COM at mid-link, K_r = 4, F_v = 1).

        Any field may be overridden with a per-joint sequence.
        """
        from jointlab.schema.core import Count, validate_value

        n = validate_value(Count, n, where="n")
        base = dict(
            masses=(10.0,) * n,
            lengths=(1.0,) * n,
            com_offsets=(0.5,) * n,
            gear_ratios=(4.0,) * n,
            viscous_friction=(1.0,) * n,
        )
        base.update(overrides)
        return cls(**base)

    @property
    def n(self) -> int:
        """Number of joints (and links)."""
        return len(self.masses)

    @property
    def armature(self) -> np.ndarray:
        """Reflected rotor inertia K_r²·J_m per joint, on the joint side [kg·m²]."""
        return np.asarray(self.gear_ratios) ** 2 * np.asarray(self.rotor_inertias)

    @property
    def drives(self) -> DriveParams:
        """The joint drives alone (gear, friction, rotor inertia)."""
        return DriveParams(self.gear_ratios, self.viscous_friction, self.rotor_inertias)

    @property
    def axial_inertias(self) -> tuple[float, ...]:
        """Moment of inertia of each link about its own long axis [kg·m²] (see AXIAL_INERTIA_RATIO)."""
        return tuple(AXIAL_INERTIA_RATIO * i for i in self.inertias)

    @property
    def reach(self) -> float:
        """Sum of the link lengths [m]."""
        return float(sum(self.lengths))

    def replace(self, **changes: Any) -> "ArmParams":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python form, for metadata JSON and experiment files."""
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, where: str = "arm") -> "ArmParams":
        """Build from a mapping (an experiment file's ``[arm]`` table); unknown keys are refused."""
        if not isinstance(data, Mapping):
            checks.refuse(where, "a table of arm parameters", data)
        names = [f.name for f in dataclasses.fields(cls)]
        checks.known_keys(where, sorted(set(data) - set(names)), names, sep=" ")
        with checks.under(where, sep="."):
            return cls(**dict(data))


@dataclass(frozen=True)
class Perturbation:
    """The result of a model-mismatch draw.

    Attributes:
        params: the perturbed (controller-side, "a_r") parameters.
        k: the standard-normal draw that was applied, shape (3,) or (3, n): rows mass, length, COM.
        draws: how many draws were needed to get a physical arm (1 when the first one was).
        n_r: the nominal-real weight of eq. 29.
        seed: the seed of the generator.
    """

    params: ArmParams
    k: np.ndarray = field(repr=False)
    draws: int
    n_r: float
    seed: int


Policy = Literal["redraw", "error"]


def perturbation(
    params: ArmParams,
    n_r: float,
    seed: int,
    *,
    per_link: bool = False,
    on_invalid: Policy = "redraw",
    max_draws: int = 1000,
) -> Perturbation:
    """Draw a mismatched arm by the report's eq. 28-29: (m_r, l_r, d_r) = (m, l, d) + n_r·k.

    ``k ~ N(0, 1)`` comes from ``numpy.random.default_rng(seed)``. As the report writes it there is
    one k per parameter kind (k1 for every mass, k2 for every length, k3 for every COM offset);
    ``per_link=True`` draws one k per link and kind instead. Each link's inertia follows its new
    mass and length, I_r = I·(m_r/m)·(l_r/l)², which for slender rods is m_r·l_r²/12. Gear ratios,
    friction and rotor inertias are not perturbed (the report's eq. 29 leaves them alone).

    A draw that gives a non-physical arm (m_r <= 0, l_r <= 0, a COM outside its link, or a number
    outside :data:`LIMITS`) is handled
    by ``on_invalid``: ``"redraw"`` (default) draws k again from the same generator until the arm is
    physical, which is deterministic for a given seed, and records the number of draws;
    ``"error"`` raises :class:`ConfigError` naming the parameter, its value and the seed.
    """
    from jointlab.schema.core import Count, Seed, validate_value
    from jointlab.schema.sections import AnyWeight

    n_r, seed = validate_value(AnyWeight, n_r, where="n_r"), validate_value(Seed, seed, where="seed")
    max_draws = validate_value(Count, max_draws, where="max_draws")
    checks.choice("on_invalid", on_invalid, ("redraw", "error"), expected="'redraw' or 'error'")
    rng = np.random.default_rng(int(seed))
    m = np.asarray(params.masses)
    length = np.asarray(params.lengths)
    d = np.asarray(params.com_offsets)
    inertia = np.asarray(params.inertias)
    shape = (3, params.n) if per_link else (3,)
    for draw in range(1, max_draws + 1):
        k = rng.standard_normal(shape)
        kk = k if per_link else np.repeat(k[:, None], params.n, axis=1)
        m_r = m + n_r * kk[0]
        l_r = length + n_r * kk[1]
        d_r = d + n_r * kk[2]
        problem = _first_unphysical(m_r, l_r, d_r)
        if problem is None:
            i_r = inertia * (m_r / m) * (l_r / length) ** 2
            try:  # within LIMITS too (a mass drawn below MuJoCo's floor is as unphysical as a negative one)
                new = params.replace(
                    masses=tuple(m_r), lengths=tuple(l_r), com_offsets=tuple(d_r), inertias=tuple(i_r)
                )
            except ConfigError as exc:
                problem = str(exc)
            else:
                return Perturbation(params=new, k=k, draws=draw, n_r=float(n_r), seed=int(seed))
        if on_invalid == "error":
            raise ConfigError(f"perturb: draw with n_r={n_r!r}, seed={seed!r} gives {problem}; the arm is not physical")
    raise ConfigError(
        f"perturb: no physical arm in {max_draws} draws with n_r={n_r!r}, seed={seed!r}; "
        "expected a smaller n_r"
    )


def _first_unphysical(m: np.ndarray, length: np.ndarray, d: np.ndarray) -> str | None:
    for i in range(m.size):
        if m[i] <= 0:
            return f"masses[{i}] = {float(m[i])!r} (expected > 0)"
        if length[i] <= 0:
            return f"lengths[{i}] = {float(length[i])!r} (expected > 0)"
        if not 0.0 <= d[i] <= length[i]:
            return f"com_offsets[{i}] = {float(d[i])!r} (expected within 0..{float(length[i])!r})"
    return None


def perturb(params: ArmParams, n_r: float, seed: int, **options: Any) -> ArmParams:
    """The perturbed parameters of :func:`perturbation` (same arguments)."""
    return perturbation(params, n_r, seed, **options).params

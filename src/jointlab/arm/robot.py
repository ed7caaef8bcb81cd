"""Model mismatch for any serial-arm URDF: the report's eq. 28-29 generalized to a 3D arm.

The report perturbs the 2R arm's masses, link lengths and COM offsets additively,
(m_r, l_r, d_r) = (m, l, d) + n_r·k with one k ~ N(0, 1) per kind. On its 10 kg, 1 m links with
the COM at 0.5 m that is a change of n_r·k·(10 %, 100 %, 100 % of l). A 3D arm has links of any
size, so :func:`perturb_urdf` applies the same *relative* sizes, per moving link i (the child of
an actuated joint):

* mass:   m_r = m·(1 + S_MASS·n_r·k_m),                      S_MASS = 0.1
* length: every joint origin translation t in link i (the vector to the next joint, i.e. the
  link's "length" l, and to any fixed frame on it) becomes t·s_l with s_l = 1 + S_LENGTH·n_r·k_l,
  S_LENGTH = 1.0;
* COM:    c_r = c·s_l·s_d with s_d = 1 + S_COM·n_r·k_d, S_COM = 1.0: the COM moves with the link
  as it scales, then slides along its own ray from the joint. The report's d_r = d + n_r·k3 at
  its d = l/2 is d·(1 + 2·n_r·k3); S_COM = 1 is half that relative shift, so that a per-link draw
  on seven links at n_r = 0.5 is physical in most draws rather than in few;
* inertia about the COM follows mass and size, I_r = I·(m_r/m)·s_l² (its orientation kept).

One k per kind (k_m, k_l, k_d) for every link as the report writes it; ``per_link=True`` draws
one per link and kind, shape (3, n). k comes from ``numpy.random.default_rng(seed)``. A draw that
gives a non-physical arm (m_r <= 0, s_l <= 0, s_d < 0, or a COM whose position along the link
axis û -- the unit vector to the next joint -- leaves [0, s_l·L] when it started inside [0, L]) is drawn again from the same generator, deterministically, as
:func:`jointlab.arm.params.perturbation` does; the number of draws is recorded. The fixed base, the
joint axes and limits and the drives (transmissions, damping) are not perturbed.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

from jointlab.arm.urdf import parse_urdf
from jointlab.errors import ConfigError, ModelError

#: Relative sizes of the perturbation per unit of n_r·k (see the module docstring).
S_MASS = 0.1
S_LENGTH = 1.0
S_COM = 1.0
ACTUATED = ("revolute", "continuous", "prismatic")


def _floats(text: str | None, where: str) -> np.ndarray:
    try:
        out = np.array([float(v) for v in (text or "0 0 0").split()])
    except ValueError:
        raise ModelError(f"URDF: {where}: expected numbers, got {text!r}") from None
    if out.shape != (3,):
        raise ModelError(f"URDF: {where}: expected 3 numbers, got {text!r}")
    return out


def _fmt(v) -> str:
    return " ".join(repr(float(x)) for x in np.atleast_1d(v))


class _Link:
    """What perturbation touches on one moving link."""

    def __init__(self, name: str, elem: ET.Element, children: list[ET.Element]):
        self.name = name
        self.inertial = elem.find("inertial")
        if self.inertial is None or self.inertial.find("mass") is None:
            raise ModelError(f"URDF: link {name!r} has no <inertial> with a <mass>")
        self.mass = float(self.inertial.find("mass").get("value"))
        origin = self.inertial.find("origin")
        if origin is None:
            origin = ET.SubElement(self.inertial, "origin", xyz="0 0 0", rpy="0 0 0")
        self.origin = origin
        self.com = _floats(origin.get("xyz"), f"link {name!r} inertial origin")
        self.inertia = self.inertial.find("inertia")
        if self.inertia is None:
            raise ModelError(f"URDF: link {name!r} has no <inertia>")
        self.children = children  # joints whose parent is this link
        self.translations = []
        for j in children:
            jo = j.find("origin")
            if jo is None:
                jo = ET.SubElement(j, "origin", xyz="0 0 0", rpy="0 0 0")
            self.translations.append((jo, _floats(jo.get("xyz"), f"joint {j.get('name')!r} origin")))
        nxt = [t for (jo, t), j in zip(self.translations, children) if j.get("type") in ACTUATED] or [t for _, t in self.translations]
        self.axis_vec = nxt[0] if nxt and np.linalg.norm(nxt[0]) > 0 else None

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.axis_vec)) if self.axis_vec is not None else 0.0


def _moving_links(root: ET.Element) -> list[_Link]:
    links = {link.get("name"): link for link in root.findall("link")}
    joints = root.findall("joint")
    by_parent: dict[str, list[ET.Element]] = {}
    for j in joints:
        parent = j.find("parent")
        if parent is None or j.find("child") is None:
            raise ModelError(f"URDF: joint {j.get('name')!r} needs a <parent> and a <child>")
        by_parent.setdefault(parent.get("link"), []).append(j)
    actuated = [j for j in joints if j.get("type") in ACTUATED]
    if not actuated:
        raise ModelError("URDF: expected actuated joints, found none")
    out = []
    for j in actuated:
        name = j.find("child").get("link")
        if name not in links:
            raise ModelError(f"URDF: joint {j.get('name')!r} names a child link {name!r} that does not exist")
        out.append(_Link(name, links[name], by_parent.get(name, [])))
    return out


def _check_args(n_r: Any, seed: Any, max_draws: Any) -> None:
    """The draw's arguments, by the schema's types (the bounds a file's [mismatch] has)."""
    from jointlab.schema.core import Count, Seed, validate_value
    from jointlab.schema.sections import AnyWeight

    validate_value(AnyWeight, n_r, where="n_r")
    validate_value(Seed, seed, where="seed")
    validate_value(Count, max_draws, where="max_draws")


def _evaluate(links: list[_Link], n_r: float, kk: np.ndarray):
    """New (mass, length scale, COM) per link, or a string naming the first non-physical value."""
    out = []
    for i, link in enumerate(links):
        m_r = link.mass * (1 + S_MASS * n_r * kk[0, i])
        s_l = 1 + S_LENGTH * n_r * kk[1, i]
        if m_r <= 0:
            return f"mass of {link.name} = {m_r!r} kg (expected > 0)"
        if s_l <= 0:
            return f"length scale of {link.name} = {s_l!r} (expected > 0)"
        s_d = 1 + S_COM * n_r * kk[2, i]
        if s_d < 0:
            return f"COM scale of {link.name} = {s_d!r} (expected >= 0: the COM would pass its joint)"
        com = link.com * s_l * s_d
        if link.axis_vec is not None:
            u = link.axis_vec / link.length
            big = link.length * s_l
            before, after = float(link.com @ u), float(com @ u)
            if 0.0 <= before <= link.length and not 0.0 <= after <= big:
                return f"COM of {link.name} at {after!r} m along the link (expected within 0..{big!r})"
        out.append((m_r, s_l, com))
    return out


def perturb_urdf(
    urdf_text: str, n_r: float, seed: int, *, per_link: bool = False, max_draws: int = 1000
) -> tuple[str, dict[str, Any]]:
    """The URDF with masses, link lengths and COMs perturbed (module docstring); and a record.

    Returns ``(new_text, info)`` with ``info`` = {n_r, seed, per_link, k (list, shape (3,) or
    (3, n): rows mass, length, COM), draws, policy "redraw", scales {mass, length, com},
    links}. The same arguments give the same bytes. ``n_r = 0`` keeps every value.

    Raises:
        ConfigError: bad n_r / seed / max_draws, or no physical arm within ``max_draws`` draws.
        ModelError: the text is not a URDF with actuated joints and inertials.
    """
    from jointlab.schema.core import Flag, validate_value

    _check_args(n_r, seed, max_draws)
    per_link = validate_value(Flag, per_link, where="per_link")
    root = parse_urdf(urdf_text, "URDF")
    links = _moving_links(root)
    n = len(links)
    rng = np.random.default_rng(int(seed))
    shape = (3, n) if per_link else (3,)
    for draw in range(1, max_draws + 1):
        k = rng.standard_normal(shape)
        kk = k if per_link else np.repeat(k[:, None], n, axis=1)
        result = _evaluate(links, float(n_r), kk)
        if not isinstance(result, str):
            break
    else:
        raise ConfigError(f"perturb: no physical arm in {max_draws} draws with n_r={n_r!r}, seed={seed!r}; expected a smaller n_r")
    for link, (m_r, s_l, com) in zip(links, result):
        link.inertial.find("mass").set("value", repr(float(m_r)))
        link.origin.set("xyz", _fmt(com))
        factor = (m_r / link.mass) * s_l**2
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if link.inertia.get(key) is not None:
                link.inertia.set(key, repr(float(float(link.inertia.get(key)) * factor)))
        for jo, t in link.translations:
            jo.set("xyz", _fmt(t * s_l))
    text = '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
    info = {
        "n_r": float(n_r),
        "seed": int(seed),
        "per_link": per_link,
        "k": k.tolist(),
        "draws": draw,
        "policy": "redraw",
        "scales": {"mass": S_MASS, "length": S_LENGTH, "com": S_COM},
        "links": [link.name for link in links],
    }
    return text, info

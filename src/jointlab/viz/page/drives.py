"""What a run's drives can give: the motor-side torque [N·m] and speed [rad/s] limits a run's peaks
are checked against on the report page.

A run whose ``[plant]`` set ``torque_limit`` / ``speed_limit`` is checked against its own (the
plant clamped at them); otherwise against the drive class of its arm, the values of the
``realistic`` preset (:mod:`jointlab.plant.presets`, sources there; the iiwa 14's from the
data-sheet joint limits divided by K_r = 160 of ``models/iiwa14.xml``). The classes are mirrored
in :data:`CLASSES` so that writing a page does not import MuJoCo and the schema (about a second
on a loaded machine); ``tests/test_page.py`` holds them equal to the presets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import PurePath
from typing import Any, Mapping

from jointlab.checks import is_number

_IIWA_GEAR = 160.0
_IIWA_TORQUE = (320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0)  # N·m, joint side
_IIWA_SPEED_DEG = (85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0)  # °/s, joint side

#: Drive class of each arm kind (the keys of :data:`jointlab.plant.presets.ARMS`): motor-side peak
#: torque [N·m] and speed [rad/s] per joint, gear ratio K_r per joint, and where they come from.
CLASSES: dict[str, dict[str, Any]] = {
    "2R": {"torque": (100.0, 100.0), "speed": (round(4500.0 * 2.0 * math.pi / 60.0, 4),) * 2,
           "gear": None,  # the run's own arm.gear_ratios
           "source": "the 2R's drive class (preset 'realistic': a 190 mm-frame servo motor, 100 N·m peak, 4500 rpm)"},
    "iiwa14": {"torque": tuple(round(t / _IIWA_GEAR, 6) for t in _IIWA_TORQUE),
               "speed": tuple(round(math.radians(v) * _IIWA_GEAR, 4) for v in _IIWA_SPEED_DEG),
               "gear": (_IIWA_GEAR,) * 7,
               "source": "the iiwa 14's data-sheet joint torques and speeds through K_r = 160 (preset 'realistic')"},
}


@dataclass(frozen=True)
class Limits:
    """Motor-side limits of one run's drives.

    Attributes:
        torque: peak motor torque per joint [N·m], or None if unknown.
        speed: peak motor speed per joint [rad/s], or None if unknown.
        gear: K_r per joint (motor speed = K_r · q̇), or None if unknown.
        source: where the limits come from (one line, for the page).
    """

    torque: tuple[float, ...] | None
    speed: tuple[float, ...] | None
    gear: tuple[float, ...] | None
    source: str


def _per_joint(value: Any, n: int) -> tuple[float, ...] | None:
    try:
        if is_number(value):
            values = (float(value),) * n
        elif isinstance(value, (list, tuple)) and len(value) == n:
            values = tuple(float(v) for v in value)
        else:
            return None
    except (TypeError, ValueError):
        return None
    return values if all(math.isfinite(v) and v > 0 for v in values) else None


def arm_kind(run: Mapping[str, Any]) -> str | None:
    """The drive class key of a run's JSON: "2R" for a planar 2-joint ``arm``, "iiwa14" for a
    ``robot`` whose MJCF file is ``iiwa14.xml``; None otherwise."""
    robot, arm = run.get("robot"), run.get("arm")
    if isinstance(robot, Mapping) and isinstance(robot.get("mjcf"), str):
        return "iiwa14" if PurePath(robot["mjcf"]).stem == "iiwa14" else None
    if isinstance(arm, Mapping) and isinstance(arm.get("lengths"), list) and len(arm["lengths"]) == 2:
        return "2R"
    return None


def limits_for(run: Mapping[str, Any], n: int) -> Limits:
    """The :class:`Limits` of a run's JSON ``run`` with ``n`` joints."""
    kind = arm_kind(run)
    klass = CLASSES.get(kind) if kind is not None else None
    if klass is not None and len(klass["torque"]) != n:
        klass = None
    arm = run.get("arm") if isinstance(run.get("arm"), Mapping) else {}
    gear = _per_joint(arm.get("gear_ratios"), n) or (klass["gear"] if klass else None)
    plant = run.get("plant") if isinstance(run.get("plant"), Mapping) else {}
    own_torque, own_speed = _per_joint(plant.get("torque_limit"), n), _per_joint(plant.get("speed_limit"), n)
    torque = own_torque or (klass["torque"] if klass else None)
    speed = own_speed or (klass["speed"] if klass else None)
    if own_torque or own_speed:
        source = "the run's own [plant] torque_limit / speed_limit"
    elif klass:
        source = klass["source"]
    else:
        source = "no drive data for this arm (no preset is written for it)"
    return Limits(torque=torque, speed=speed, gear=gear, source=source)

"""The chain around a law, once for single runs and batches: what the controller measures and what
the motor delivers, on (B, n) arrays.

The loop binds the chain to its row buffer of a :class:`Layout` (B, width) once
(:meth:`Chain.bind`); each control period :meth:`Chain.measure` fills the true state, the rotor
state (elastic drives) and the measured state from MuJoCo's qpos/qvel; the law reads the measured
state and writes the command; :meth:`Chain.actuate` turns the command into the torque the plant
receives. On the ideal plant the chain is the exact
state and the torque as commanded: the loop has one way to read the state and write the torque.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from jointlab.plant.actuators import Actuators
from jointlab.plant.options import PlantOptions
from jointlab.plant.sensors import Sensors


@dataclass(frozen=True)
class Layout:
    """Columns of a row of the loop's buffer and logs (n joints), in order:

    x (q, q̇ true, 2n) | u (torque received, n) | x_meas (2n, when sensing is not exact) |
    u_cmd (n, when actuation is not ideal) | motor (q, q̇ of the rotors, 2n, when elastic) |
    saturated (n, 0/1, when the torque is limited).
    """

    n: int
    sensing: bool = False
    actuation: bool = False
    elastic: bool = False
    limits: bool = False

    @classmethod
    def of(cls, options: PlantOptions, n: int) -> "Layout":
        # an elastic drive's encoder reads the rotor, not the link: the measurement is its own column
        return cls(n, not options.ideal_sensing or options.elastic, not options.ideal_actuation, options.elastic,
                   options.torque_limit is not None)

    def _segments(self) -> dict[str, slice]:
        n, at, out = self.n, 0, {}
        for name, width, on in (("x", 2 * n, True), ("u", n, True), ("x_meas", 2 * n, self.sensing),
                                ("u_cmd", n, self.actuation), ("motor", 2 * n, self.elastic), ("saturated", n, self.limits)):
            if on:
                out[name] = slice(at, at + width)
                at += width
        return out

    @property
    def width(self) -> int:
        return max(s.stop for s in self._segments().values())

    def segment(self, name: str) -> slice | None:
        """Columns of ``name`` ("x", "u", "x_meas", "u_cmd", "motor", "saturated"), or None if absent."""
        return self._segments().get(name)

    @property
    def law_x(self) -> slice:
        """What the law reads: the measured state."""
        return self.segment("x_meas") or self.segment("x")

    @property
    def law_u(self) -> slice:
        """What the law writes: the command."""
        return self.segment("u_cmd") or self.segment("u")

    @property
    def ideal(self) -> bool:
        return not (self.sensing or self.actuation or self.elastic)


class Chain:
    """Sensors and actuators of the plant of ``options`` for a batch of ``size`` simulations.

    Args:
        options: the plant options. gear: K_r per joint (n,). dt: control period [s].
        link_adr, rotor_adr: qpos/qvel addresses of the joints and of their rotors (None if rigid).
        noise_keys: per simulation, the key of its sensor noise (:func:`~jointlab.plant.sensors.noise_generator`).
    """

    def __init__(self, options: PlantOptions, layout: Layout, gear: np.ndarray, dt: float, size: int,
                 link_adr: np.ndarray, rotor_adr: np.ndarray | None, noise_keys: Sequence[int | None] | None = None):
        self.layout, self.n, self.gear = layout, layout.n, np.asarray(gear, dtype=float)
        self.link, self.rotor = _columns(link_adr), None if rotor_adr is None else _columns(rotor_adr)
        self.sensors = Sensors(options, self.gear, dt, size, noise_keys) if not options.ideal_sensing else None
        self.actuators = Actuators(options, self.n, size) if layout.actuation else None
        seg = layout.segment
        self.x, self.u, self.x_meas, self.u_cmd = seg("x"), seg("u"), seg("x_meas"), seg("u_cmd")
        self.motor, self.sat = seg("motor"), seg("saturated")
        self.saturated = np.zeros((size, self.n), dtype=bool)

    @classmethod
    def ideal(cls, gear: np.ndarray, dt: float, size: int) -> "Chain":
        """The chain of an ideal plant whose first n qpos/qvel entries are its joints (a bare MjModel)."""
        gear = np.asarray(gear, dtype=float)
        return cls(PlantOptions(), Layout(gear.size), gear, dt, size, np.arange(gear.size), None)

    def bind(self, row: np.ndarray) -> None:
        """Make, once, the views of the loop's row buffer ``row`` (B, width) that :meth:`measure`
        and :meth:`actuate` fill every period."""
        n = self.n
        x = row[:, self.x]
        self.x_q, self.x_dq = x[:, :n], x[:, n:]
        # the encoder is on the motor: the rotors' block with an elastic drive, the joints' otherwise
        self.source = row[:, self.motor] if self.motor is not None else x
        self.m_q, self.m_dq = self.source[:, :n], self.source[:, n:]
        self.meas = row[:, self.x_meas] if self.x_meas is not None else None
        self.cmd, self.applied = (row[:, self.u_cmd] if self.u_cmd is not None else None), row[:, self.u]
        self.sat_column = row[:, self.sat] if self.sat is not None else None

    def measure(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Fill the bound row's true, rotor and measured state from MuJoCo's (B, nq), (B, nv)."""
        self.x_q[...] = qpos[:, self.link]
        self.x_dq[...] = qvel[:, self.link]
        if self.motor is not None:
            self.m_q[...] = qpos[:, self.rotor]
            self.m_dq[...] = qvel[:, self.rotor]
        if self.sensors is not None:
            self.sensors.measure(self.m_q, self.m_dq, self.meas)
        elif self.meas is not None:  # exact sensing of the rotor
            self.meas[...] = self.source

    def motor_speed(self) -> np.ndarray:
        """K_r·q̇ of the rotors (the link joints when rigid) [rad/s, motor side], of the bound row."""
        return self.m_dq * self.gear

    def actuate(self) -> bool:
        """The torque the plant receives into the bound row's u, from its command; True if any is limited."""
        if self.actuators is None:
            return False
        self.actuators.apply(self.cmd, self.motor_speed(), self.applied, self.saturated)
        if self.sat_column is not None:
            self.sat_column[...] = self.saturated
            return bool(self.saturated.any())
        return False


def _columns(adr: np.ndarray) -> slice | np.ndarray:
    """qpos/qvel addresses as a slice when consecutive (a view, no copy each period), else the array."""
    adr = np.asarray(adr, dtype=int)
    if adr.size and np.array_equal(adr, np.arange(adr[0], adr[0] + adr.size)):
        return slice(int(adr[0]), int(adr[0]) + adr.size)
    return adr

"""What the controller measures: the encoder's steps, noise, and the velocity estimate.

All on arrays with a leading batch axis (B, n), joint side. One :class:`Sensors` serves a whole
batch (the ``[plant]`` options are the experiment's); its state (the previous reading, the
filtered velocity) is its own, and each simulation has its own noise generator, seeded from the
run's ``seed`` and the simulation's own key (:func:`noise_generator`): members of a batch with
different keys (Monte Carlo draws) read different noise, and a member reads what its single run
with the same key reads.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from jointlab.plant.options import PlantOptions


def noise_generator(seed: int, key: int | None) -> np.random.Generator:
    """The noise generator of one simulation: from ``seed`` alone when it has no key (a single run
    of a nominal experiment), else from (``seed``, ``key``), e.g. its mismatch draw's seed."""
    return np.random.default_rng(seed if key is None else [seed, key])


class Sensors:
    """Joint position from an encoder on the motor (steps of 2π/(counts·K_r)) plus Gaussian noise;
    velocity exact or the backward difference of the reading, low-passed (first order).

    Args:
        options: the plant options (``encoder_counts``, ``position_noise``, ``seed``, ``velocity``,
            ``velocity_cutoff_hz``).
        gear: K_r per joint, (n,). dt: the control period [s]. size: B.
        keys: per simulation, the key its noise is drawn with (None: the seed alone), or None for all.
    """

    def __init__(self, options: PlantOptions, gear: np.ndarray, dt: float, size: int,
                 keys: Sequence[int | None] | None = None):
        n = gear.size
        counts = options.per_joint("encoder_counts", n)
        #: one encoder step, joint side [rad], or None for a continuous reading
        self.step = None if counts is None else 2.0 * math.pi / (counts * gear)
        self.noise = options.position_noise
        # one generator per simulation: a batch member reads what its single run with its key reads
        self.rngs = [noise_generator(options.seed, None if keys is None else keys[i]) for i in range(size)]
        self.difference = options.velocity == "difference"
        fc = options.velocity_cutoff_hz
        #: weight of the new sample in the velocity filter (1: no filter); exact for a first-order
        #: low-pass whose input is held over the period
        self.alpha = 1.0 if fc is None else 1.0 - math.exp(-2.0 * math.pi * fc * dt)
        self.dt = dt
        self.previous = None  # last position reading (B, n)
        self.velocity = np.zeros((size, n))

    def position(self, q: np.ndarray) -> np.ndarray:
        """The reading of joint positions ``q`` [rad], (B, n)."""
        out = q.copy()
        if self.noise > 0:
            for i, rng in enumerate(self.rngs):
                out[i] += rng.normal(0.0, self.noise, size=q.shape[1])
        if self.step is not None:
            out = np.round(out / self.step) * self.step
        return out

    def measure(self, q: np.ndarray, dq: np.ndarray, out: np.ndarray) -> None:
        """Write the measured (q, q̇) of true (q, q̇) [rad, rad/s] into ``out`` (B, 2n)."""
        n = q.shape[1]
        reading = self.position(q)
        out[:, :n] = reading
        if not self.difference:
            out[:, n:] = dq
            return
        if self.previous is not None:  # the first sample has no previous one: the estimate starts at 0
            raw = (reading - self.previous) / self.dt
            self.velocity += self.alpha * (raw - self.velocity)
        self.previous = reading
        out[:, n:] = self.velocity

"""What a drive measures of its joint, as real modules measure it: a quantised encoder, a
velocity estimated from it, a torque sensor with its own offset, gain error and noise; and
what it does with a torque reference: one cycle later, through a torque constant that is
not quite the catalog's.

Each unit's offsets and errors are drawn once from its serial (and the plant's seed) within
the ranges of its module's `plant` section, so a unit keeps them in every robot it is
bolted into, as a real one does.
"""

from __future__ import annotations

import zlib
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..catalog.schema import Plant as PlantSection
from .kernels import encoder_read


def unit_rng(seed: int, serial: int, part: str) -> np.random.Generator:
    """The generator of one unit's own errors (the same in every robot it is part of)."""
    return np.random.default_rng([seed, serial, zlib.crc32(part.encode())])


@dataclass(frozen=True)
class UnitErrors:
    """Every joint's drawn errors, in joint order."""

    torque_offset: np.ndarray  # N m, added by the torque sensor
    torque_gain: np.ndarray  # the torque sensor's gain (1 + error)
    torque_constant: np.ndarray  # what the actuator applies per N m it is told
    asymmetry: np.ndarray  # Coulomb friction scales by 1 + this for positive speeds, 1 - this for negative

    @classmethod
    def draw(cls, sections: list[PlantSection], serials: list[int], seed: int) -> "UnitErrors":
        """Each unit's errors, within its section's ranges, from its serial."""
        rows = []
        for p, serial in zip(sections, serials):
            rng = unit_rng(seed, serial, "plant")
            u = rng.uniform(-1.0, 1.0, 3)
            rows.append((u[0] * p.torque_offset, 1 + u[1] * p.torque_gain_error, 1 + u[2] * p.torque_constant_error,
                         p.coulomb_asymmetry * (1.0 if rng.random() < 0.5 else -1.0)))
        a = np.array(rows, dtype=float).reshape(len(sections), 4)
        return cls(*(a[:, k].copy() for k in range(4)))


class Draws:
    """Standard normal samples, a row per step, drawn a thousand steps at a time (one call to
    the generator per step costs more than the rest of a sensor's reading)."""

    BLOCK = 1024

    def __init__(self, rng: np.random.Generator, n: int) -> None:
        self.rng, self.n = rng, n
        self._block, self._k = np.empty((0, n)), 0

    def next(self) -> np.ndarray:
        """The next step's samples (one per joint)."""
        if self._k == len(self._block):
            self._block, self._k = self.rng.standard_normal((self.BLOCK, self.n)), 0
        self._k += 1
        return self._block[self._k - 1]


class Encoders:
    """Positions quantised to each encoder's step; velocity as a drive estimates it (the
    difference of consecutive readings through a first-order filter), plus noise. A joint
    without an encoder resolution reads the exact state."""

    def __init__(self, sections: list[PlantSection], dt: float, rng: np.random.Generator) -> None:
        bits = [p.encoder_bits for p in sections]
        self.step = np.array([2 * np.pi / 2**b if b else 0.0 for b in bits])
        self.exact = self.step == 0
        self._per_step = np.where(self.exact, 1.0, 1.0 / np.where(self.exact, 1.0, self.step))
        self._unit = np.where(self.exact, 1.0, self.step)
        self.alpha = np.array([1 - np.exp(-2 * np.pi * p.velocity_filter_hz * dt) for p in sections])
        self.noise = np.array([p.velocity_noise for p in sections])
        self.dt, self.rng = dt, rng
        self.ideal = bool(self.exact.all() and not self.noise.any())  # the true state, as it is
        self._mixed, self._exact, self._noisy_v = bool(self.exact.any()), bool(self.exact.all()), bool(self.noise.any())
        self._draws, self._none = Draws(rng, len(sections)), np.zeros(len(sections))
        self._last = self._velocity = None

    def quantised(self, q: np.ndarray) -> np.ndarray:
        """The encoder's reading of `q`."""
        if self._exact:
            return q.copy()
        steps = np.round(q * self._per_step) * self._unit
        return np.where(self.exact, q, steps) if self._mixed else steps

    def reset(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """At rest (or moving at `v`): the estimate starts settled."""
        self._last, self._velocity = self.quantised(q), np.array(v, dtype=float)
        return self._last.copy(), self._noisy(self._velocity.copy())

    def read_at(self, qpos: np.ndarray, qadr: np.ndarray, qvel: np.ndarray, vadr: np.ndarray):
        """One sample: (position, velocity) as the drives report them, of the joints at those
        addresses of MuJoCo's state arrays."""
        if self.ideal:
            return qpos[qadr], qvel[vadr]
        q_out, v_out = np.empty(len(qadr)), np.empty(len(qadr))
        encoder_read(qpos, qadr, qvel, vadr, self._per_step, self._unit, self.exact, self.alpha, self.dt, self.noise,
                     self._draws.next() if self._noisy_v else self._none, self._last, self._velocity, q_out, v_out)
        return q_out, v_out

    def _noisy(self, v: np.ndarray) -> np.ndarray:
        return v + self._draws.next() * self.noise if self._noisy_v else v


class TorqueSensors:
    """A link-side torque sensor per joint: gain error, offset, white noise."""

    def __init__(self, sections: list[PlantSection], errors: UnitErrors, rng: np.random.Generator) -> None:
        self.noise = np.array([p.torque_noise for p in sections])
        self.gain, self.offset, self.rng = errors.torque_gain, errors.torque_offset, rng
        self._noisy = bool(self.noise.any())
        self._draws = Draws(rng, len(sections))
        self.ideal = bool((self.gain == 1).all() and not self.offset.any() and not self._noisy)

    def read(self, tau: np.ndarray) -> np.ndarray:
        """What the sensors say of the torques `tau`."""
        if self.ideal:
            return tau.copy()
        out = self.gain * tau + self.offset
        return out + self._draws.next() * self.noise if self._noisy else out


class Actuators:
    """Torque references applied `delay_cycles` later, each through its unit's torque
    constant (the most delay among the joints for all: one bus, one cycle)."""

    def __init__(self, sections: list[PlantSection], errors: UnitErrors) -> None:
        n = len(sections)
        self.delay = max((p.delay_cycles for p in sections), default=0)
        self.constant = errors.torque_constant
        self.exact = bool((self.constant == 1).all())
        self._queue: deque[np.ndarray] = deque([np.zeros(n)] * self.delay)

    def reset(self) -> None:
        """Nothing in flight (a plant put at rest)."""
        for k in range(len(self._queue)):
            self._queue[k] = np.zeros_like(self.constant)

    def apply(self, reference: np.ndarray, local: np.ndarray | None = None) -> np.ndarray:
        """The torque the motors give this step for the reference sent now; `local` joints
        take theirs from their own drive (a hold), without the bus's delay."""
        now = np.asarray(reference, float)
        if not self.delay and self.exact:
            return now
        if self.delay:
            self._queue.append(now.copy())
            delayed = self._queue.popleft()
            now = delayed if local is None else np.where(local, now, delayed)
        return self.constant * now

"""The joint modules' own controllers (paper Sec. V-A): a drive follows the master's torque
reference while it has one, and otherwise holds its position: its brake engages (a very
stiff damper, so a joint creeps by a fraction of a milliradian per second under full load)
and its local loop takes up the load and removes the creep.

A drive holds when the master asks it to (the halt bit of its controlword), when its
process-data watchdog has run out, when its ESC is below OP, and from power-up until the
master first commands it. Taking over is bumpless: the loop's integrator starts from the
last torque the drive applied, so the joint does not drop when the master's references
stop; when the master comes back it takes over at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DriveLoop:
    """The gains of the drives' local position loop (per joint, all modules alike)."""

    stiffness: float = 3000.0  # N m/rad
    damping: float = 40.0  # N m s/rad
    integral: float = 30000.0  # N m/(rad s): the integrator takes up a steady load within ~0.1 s
    brake: float = 1e5  # N m s/rad, while holding (simulated as joint damping, which MuJoCo integrates implicitly)


class Drives:
    """The drives of one robot, joint by joint: which ones hold, and where."""

    def __init__(self, n: int, loop: DriveLoop = DriveLoop()) -> None:
        self.loop = loop
        self.holding = np.ones(n, dtype=bool)  # at power-up every drive holds
        self.target = np.full(n, np.nan)  # the position each holding drive keeps
        self.integral = np.zeros(n)
        self.applied = np.zeros(n)

    def torque(self, reference: np.ndarray, hold: np.ndarray, q: np.ndarray, v: np.ndarray, dt: float) -> np.ndarray:
        """The torque each drive applies this step: the reference where it follows the master,
        its own loop where `hold` (or where it has never had a reference)."""
        starting = hold & ~self.holding
        self.target[starting] = q[starting]
        self.integral[starting] = self.applied[starting]  # bumpless: keep what it applied
        fresh = hold & np.isnan(self.target)  # powered up holding: keep where it is
        self.target[fresh] = q[fresh]
        self.holding = hold.copy()
        out = np.where(hold, 0.0, reference)
        if hold.any():
            k = self.loop
            e = self.target[hold] - q[hold]
            self.integral[hold] += k.integral * e * dt
            out[hold] = k.stiffness * e - k.damping * v[hold] + self.integral[hold]
        self.applied = out
        return out

    def carry(self, old: "Drives", index: dict[int, int]) -> None:
        """Keep the holding state of the drives that stay (`index`: new joint -> old joint)."""
        for new, prev in index.items():
            self.holding[new] = old.holding[prev]
            self.target[new] = old.target[prev]
            self.integral[new] = old.integral[prev]
            self.applied[new] = old.applied[prev]


class TorqueLoops:
    """Every drive's link-torque loop, run `substeps` times per master period with the joint
    state of the period's start (the joint moves little in a millisecond; friction does not
    change sign within it but at a reversal, which is where a residual remains).

    The link torque is the motor torque plus the friction acting on the joint (negative
    against the motion); the sensor measures it with noise, through a first-order filter.
    """

    def __init__(self, drives, effort: np.ndarray, period: float, rng: np.random.Generator, errors) -> None:
        hz = max(d.loop_hz for d in drives)
        self.substeps = max(1, int(round(hz * period)))
        dt = period / self.substeps
        self.dt = dt
        self.gain = np.array([d.gain for d in drives])
        self.integral_gain = np.array([d.integral for d in drives])
        self.alpha = np.array([1 - np.exp(-2 * np.pi * d.sensor_bandwidth_hz * dt) for d in drives])
        self.noise = np.array([d.sensor_noise for d in drives])
        self.gain, self.offset = errors.torque_gain, errors.torque_offset  # the sensor's own (sim.sensors.UnitErrors)
        self.effort = effort
        self.rng = rng
        n = len(drives)
        self.sensed = np.zeros(n)  # the filtered link-torque measurement
        self.integrator = np.zeros(n)

    def motor(self, reference: np.ndarray, friction: np.ndarray, direct: np.ndarray) -> np.ndarray:
        """The motor torque over this period (the mean of the substeps). `direct` joints (a
        drive holding on its brake) apply the reference as it is, loop reset."""
        total = np.zeros_like(reference)
        m = reference + self.integrator
        noise = self.rng.normal(0.0, 1.0, (self.substeps, len(reference))) * self.noise
        for k in range(self.substeps):
            link = m + friction
            self.sensed += self.alpha * (self.gain * link + self.offset + noise[k] - self.sensed)
            e = reference - self.sensed
            self.integrator += self.integral_gain * e * self.dt
            m = np.minimum(np.maximum(reference + self.gain * e + self.integrator, -self.effort), self.effort)
            total += m
        out = total / self.substeps
        if direct.any():
            out[direct] = reference[direct]
            self.integrator[direct] = 0.0
            self.sensed[direct] = self.gain[direct] * (reference[direct] + friction[direct]) + self.offset[direct]
        return out

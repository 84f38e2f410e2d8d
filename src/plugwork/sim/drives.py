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

"""Joint friction as gears have it, not as the estimator's law has it: static friction above
Coulomb's falling off with speed (Stribeck), a direction that rubs more than the other, a
part that grows with the transmitted torque, and all of it drifting as the gear warms.

MuJoCo keeps the friction: its frictionloss constraint holds a joint at rest exactly (an
explicit Coulomb term would chatter at 1 kHz) and its damping is integrated implicitly.
This law only sets both, joint by joint, before each step.
"""

from __future__ import annotations

import numpy as np

from ..catalog.schema import Plant as PlantSection
from .kernels import friction_levels


class FrictionLaw:
    """Every joint's friction levels from the model's viscous and Coulomb values."""

    def __init__(self, viscous: np.ndarray, coulomb: np.ndarray, sections: list[PlantSection],
                 asymmetry: np.ndarray) -> None:
        self.viscous, self.coulomb = np.asarray(viscous, float), np.asarray(coulomb, float)
        self.static = np.array([p.stribeck_ratio for p in sections])
        self.speed = np.array([p.stribeck_velocity for p in sections])
        self.load = np.array([p.load_friction for p in sections])
        self.drift = np.array([p.temperature_drift for p in sections])
        self.asymmetry = asymmetry
        # whether the levels change from step to step (not in the model's own world)
        self._second, self._warmth = -1, np.ones_like(self.drift)
        self.varies = bool((self.static != 1).any() or self.load.any() or self.drift.any() or asymmetry.any())

    def warmth(self, t: float) -> np.ndarray:
        """The friction's scale after `t` seconds of running (never below a tenth; worked out
        again once a second of running: it changes by a tiny fraction in one)."""
        second = int(t)
        if second != self._second:
            self._second, self._warmth = second, np.maximum(0.1, 1.0 + self.drift * (second / 60.0))
        return self._warmth

    def levels(self, v: np.ndarray, transmitted: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(damping N m s/rad, friction loss N m) for joints moving at `v` and passing `transmitted` N m."""
        n = len(self.viscous)
        damping, loss = np.empty(n), np.empty(n)
        self.write(np.asarray(v, float), np.arange(n), np.asarray(transmitted, float), t, np.zeros(n, dtype=bool), 0.0,
                   damping, loss)
        return damping, loss

    def write(self, qvel: np.ndarray, vadr: np.ndarray, transmitted: np.ndarray, t: float, braked: np.ndarray,
              brake: float, damping_out: np.ndarray, loss_out: np.ndarray) -> None:
        """The levels written straight into MuJoCo's dof_damping and dof_frictionloss (at `vadr`);
        braked joints get the brake's damping."""
        friction_levels(qvel, vadr, transmitted, self.warmth(t), self.viscous, self.coulomb, self.asymmetry, self.load,
                        self.static, self.speed, braked, brake, damping_out, loss_out)

    def torque(self, v: np.ndarray, transmitted: np.ndarray, t: float) -> np.ndarray:
        """The friction torque on joints moving at `v` (against the motion; 0 at rest)."""
        damping, level = self.levels(v, transmitted, t)
        return -damping * v - level * np.sign(v)

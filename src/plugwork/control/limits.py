"""Joint limits as bounds on the joint acceleration of the next control period."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.robot import RobotModel
from .kernels import limit_bounds
from .stack import StackSpec

#: position limits are kept this far inside the catalog range (rad), velocity by this fraction,
#: so that one period of discretisation never crosses the catalog value
POSITION_MARGIN = 0.01
VELOCITY_MARGIN = 0.98


@dataclass(frozen=True)
class JointLimits:
    """The joint limits the stack respects, scaled and kept inside the catalog's by a margin."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    effort: np.ndarray
    influence: np.ndarray  # the dampers (stack.LimitDampers), by joint
    gain: np.ndarray
    velocity_time: np.ndarray
    use_position: bool
    use_velocity: bool
    use_acceleration: bool
    use_torque: bool

    @classmethod
    def of(cls, robot: RobotModel, spec: StackSpec) -> "JointLimits":
        """The limits of a robot under a stack spec."""
        j = robot.joints
        scale = spec.limits
        arr = lambda f: np.array([f(x) for x in j], dtype=float)
        return cls(
            lower=arr(lambda x: x.lower) + POSITION_MARGIN,
            upper=arr(lambda x: x.upper) - POSITION_MARGIN,
            velocity=arr(lambda x: x.velocity) * scale.velocity * VELOCITY_MARGIN,
            acceleration=arr(lambda x: x.acceleration) * scale.acceleration,
            effort=arr(lambda x: x.effort) * scale.torque,
            influence=np.full(len(j), spec.limit_dampers.influence),
            gain=np.full(len(j), spec.limit_dampers.gain),
            velocity_time=np.full(len(j), spec.limit_dampers.velocity_time),
            use_position="joint_position" in spec.constraints,
            use_velocity="joint_velocity" in spec.constraints,
            use_acceleration="joint_acceleration" in spec.constraints,
            use_torque="joint_torque" in spec.constraints,
        )

    def bounds(self, q: np.ndarray, v: np.ndarray, nle: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """lower ≤ [δτ; q̈] ≤ upper for the next period (see kernels.limit_bounds)."""
        return limit_bounds(
            q, v, nle, self.effort, self.lower, self.upper, self.velocity, self.acceleration, self.influence,
            self.gain, self.velocity_time, dt,
            self.use_position, self.use_velocity, self.use_acceleration, self.use_torque,
        )

"""Tasks bound to one robot model: each turns the current state into rows A δτ ≈ b."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .kernels import cartesian_rows, posture_rows
from .stack import CartesianTaskSpec, Posture

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass
class Reference:
    """Desired pose (base frame, 4x4), velocity and acceleration (linear, angular; base axes)."""

    pose: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(6))
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(6))


class CartesianTask:
    """Cartesian impedance on one frame: linear rows in base axes, angular rows in the frame's
    axes. `source` is the task as the spec states it (a position or pen-axis task is an
    impedance with axes left free); `set_gains` changes only the spec's own impedances."""

    def __init__(self, source: CartesianTaskSpec, frame: str, frame_id: int) -> None:
        self.source = source
        self.spec = spec = source.impedance()
        self.frame = frame
        self.frame_id = frame_id
        k = np.asarray(spec.stiffness, dtype=float)
        self.select = np.flatnonzero(k > 0)
        self.root_w = np.sqrt(spec.axis_weights()[self.select])
        self.k = k[self.select]
        # with yaw free and roll, pitch held, only the tilt of the frame's Z axis is an error
        self.free_twist = bool(k[5] == 0 and k[3] > 0 and k[4] > 0)
        self.task_mass = spec.desired_mass == "task"
        mass = np.ones(6) if self.task_mass else np.asarray(spec.desired_mass, dtype=float)
        self.gain_d = 2 * spec.damping_ratio * np.sqrt(self.k / mass[self.select])
        self.gain_k = self.k / mass[self.select]
        self.reference = Reference(np.eye(4))
        # the integral term (CartesianImpedance.integral_*) by selected axis: linear, then angular values
        angular = (self.select >= 3).astype(int)
        self.integral_rate = np.full(len(self.select), 1.0 / spec.integral_time if spec.integral_time else 0.0)
        self.integral_limit = np.array(spec.integral_limit)[angular]
        self.integral_band = np.array(spec.integral_band)[angular]
        self.integral = np.zeros((5, 6))  # z, 1/T_i, limit, band, e; the controller's stacked array once bound

    def rows(self, model, data, q, v, M, Minv) -> tuple[np.ndarray, np.ndarray]:
        """This state's rows A δτ ≈ b (kernels.cartesian_rows)."""
        oMf = data.oMf[self.frame_id]
        ref = self.reference
        return cartesian_rows(
            pin.getFrameJacobian(model, data, self.frame_id, _LWA),
            pin.getFrameClassicalAcceleration(model, data, self.frame_id, _LWA).vector,
            oMf.rotation, oMf.translation, ref.pose, ref.velocity, ref.acceleration, v, Minv,
            self.select, self.k, self.spec.damping_ratio, self.free_twist, self.task_mass, self.gain_d, self.gain_k,
            self.root_w, self.integral,
        )

    def pose(self, data) -> np.ndarray:
        """The frame's pose now (4×4), from a Data with frame placements."""
        return data.oMf[self.frame_id].homogeneous.copy()


class PostureTask:
    """Joint-space impedance, weighted by M⁻¹ so that it acts dynamically consistently, and by joint."""

    def __init__(self, spec: Posture, target: np.ndarray, joints: list[str]) -> None:
        self.spec = spec
        self.target = np.array(target, dtype=float)
        self.root_w = np.sqrt(spec.joint_weights(joints))

    def rows(self, model, data, q, v, M, Minv) -> tuple[np.ndarray, np.ndarray]:
        """This state's rows A δτ ≈ b (kernels.posture_rows)."""
        return posture_rows(q, v, M, self.target, self.spec.stiffness, self.spec.damping_ratio, self.root_w)

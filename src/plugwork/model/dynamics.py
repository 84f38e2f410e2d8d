"""A thin façade over Pinocchio: named frames, the usual algorithms, nothing in between.

Each method is one Pinocchio call on a pre-allocated Data, so it runs at Pinocchio speed.
Frame names are checked once (Pinocchio's getFrameId does not raise on unknown names).

`data` is the model's one Data, for the loop thread: the controller and every plugin work in
it (a Data grows as DOF³ — gigabytes for hundreds of DOF — and each use computes what it
reads). Another thread makes its own (`model.createData()`): Data is not thread-safe.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import ModelError

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Dynamics:
    """The robot's Pinocchio model with its one Data; refuses a moving body without positive
    mass and inertia (a catalog mistake would otherwise give NaN dynamics later)."""

    def __init__(self, model: pin.Model) -> None:
        inertias = [model.inertias[i] for i in range(1, model.njoints)]
        if inertias:
            smallest = np.linalg.eigvalsh(np.array([Y.inertia for Y in inertias]))[:, 0]  # one call for all
            for i, (Y, low) in enumerate(zip(inertias, smallest), start=1):
                if Y.mass <= 0 or low <= 0:
                    raise ModelError(f"joint {model.names[i]} moves a body without positive mass and inertia")
        self.model = model
        self.data = model.createData()
        self.joint_names = tuple(model.names[1:])

    @property
    def nq(self) -> int:
        """Configuration size (every joint is one revolute or prismatic: nq == nv)."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Velocity size."""
        return self.model.nv

    def frame_id(self, name: str) -> int:
        """A frame's id; a clear ModelError for an unknown name."""
        if not self.model.existFrame(name):
            raise ModelError(f"no frame named {name!r} in the model")
        return self.model.getFrameId(name)

    def total_mass(self) -> float:
        """Every body, including those welded to the world (computeTotalMass leaves them out)."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    def frame_pose(self, frame: int, q: np.ndarray) -> np.ndarray:
        """Pose of a frame (id from frame_id) in the world, as a 4x4 matrix."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[frame].homogeneous

    def frame_jacobian(self, frame: int, q: np.ndarray) -> np.ndarray:
        """6 x nv, linear rows first, at the frame origin with world-aligned axes."""
        return pin.computeFrameJacobian(self.model, self.data, q, frame, _WORLD_ALIGNED)

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Inverse dynamics τ(q, q̇, q̈), rotor inertia included."""
        return pin.rnea(self.model, self.data, q, v, a)

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics q̈(q, q̇, τ)."""
        return pin.aba(self.model, self.data, q, v, tau)

    def crba(self, q: np.ndarray) -> np.ndarray:
        """Joint-space mass matrix, symmetric (Pinocchio fills the upper triangle only)."""
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def nonlinear_effects(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """n(q, v): Coriolis, centrifugal and gravity torques."""
        return pin.nonLinearEffects(self.model, self.data, q, v)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q): the torques that hold the robot still at q."""
        return pin.computeGeneralizedGravity(self.model, self.data, q)

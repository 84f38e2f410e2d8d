"""The robot's links as transforms, as robot_state_publisher gives them: each link in its
parent link's frame, moving joints on /tf and fixed ones on /tf_static. Built from the body
tree alone, in the recording's writer process."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..model.bodies import BodyTree
from ..model.native import build_model

#: one transform: parent link, child link, translation (m), quaternion (x, y, z, w)
Transform = tuple[str, str, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class _Link:
    parent: str
    child: str
    parent_id: int
    child_id: int


class LinkFrames:
    """Forward kinematics of one model, link by link."""

    def __init__(self, bodies: BodyTree) -> None:
        self.model = build_model(bodies)
        self.data = self.model.createData()
        self.root = bodies.root

        def link(parent: str, child: str) -> _Link:
            return _Link(parent, child, self.model.getFrameId(parent), self.model.getFrameId(child))

        self._moving = [link(e.parent, e.child) for e in bodies.edges if e.kind != "fixed"]
        self._fixed = [link(e.parent, e.child) for e in bodies.edges if e.kind == "fixed"] + [
            link(f.parent, f.name) for f in bodies.frames]

    def moving(self, q: np.ndarray) -> list[Transform]:
        """The moving joints' child links in their parents' frames at `q`."""
        return self._transforms(self._moving, q)

    def fixed(self) -> list[Transform]:
        """The fixed joints' (the same at every q)."""
        return self._transforms(self._fixed, pin.neutral(self.model))

    def position(self, frame: str, q: np.ndarray) -> np.ndarray:
        """A frame's origin in the base frame at `q`."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.model.getFrameId(frame)].translation.copy()

    def _transforms(self, links: list[_Link], q: np.ndarray) -> list[Transform]:
        pin.framesForwardKinematics(self.model, self.data, q)
        out = []
        for k in links:
            rel = self.data.oMf[k.parent_id].actInv(self.data.oMf[k.child_id])
            out.append((k.parent, k.child, rel.translation.copy(), pin.Quaternion(rel.rotation).coeffs().copy()))
        return out

"""Self-collision and obstacle collision at a candidate's solutions, with coal through
Pinocchio's geometry model: the collision shapes of φ placed on the model's body frames
(the same as the URDF's, without writing and parsing it)."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from ..model.robot import RobotModel
from ..spatial import transform


def _shape(s):
    if s.box is not None:
        return coal.Box(*s.box)
    if s.cylinder is not None:
        return coal.Cylinder(*s.cylinder)
    if s.sphere is not None:
        return coal.Sphere(s.sphere)
    return None


def geometry_model(robot: RobotModel) -> pin.GeometryModel:
    """Every collision shape of the robot on its body frame (URDF parsing for meshes)."""
    model = robot.dynamics.model
    shapes = [(b, k, g, _shape(g.shape)) for b in robot.bodies.bodies for k, g in enumerate(b.collision)]
    if any(s is None for *_, s in shapes):
        return pin.buildGeomFromUrdfString(model, robot.urdf, pin.GeometryType.COLLISION)
    geometry = pin.GeometryModel()
    for b, k, g, shape in shapes:
        fid = model.getFrameId(b.name)
        frame = model.frames[fid]
        placement = frame.placement * pin.SE3(transform(g.origin.xyz, g.origin.rpy))
        geometry.addGeometryObject(pin.GeometryObject(f"{b.name}_{k}", frame.parentJoint, fid, placement, shape))
    return geometry


class Collider:
    """The robot's collision shapes and the task's obstacles, built once, to be asked at many
    configurations.

    Robot pairs are checked across two joints or more: shapes on one rigid group cannot
    move against each other, and the two sides of a joint meet at its connector by design.
    Obstacles are checked against every shape, the base's included."""

    def __init__(self, robot: RobotModel, obstacles: list[np.ndarray], sizes: list[tuple[float, float, float]]) -> None:
        model = self.model = robot.dynamics.model
        geometry = self.geometry = geometry_model(robot)
        robot_geoms = geometry.ngeoms
        for k, (pose, size) in enumerate(zip(obstacles, sizes)):
            geometry.addGeometryObject(pin.GeometryObject(f"obstacle_{k}", 0, 0, pin.SE3(pose), coal.Box(*size)))
        joint = [g.parentJoint for g in geometry.geometryObjects]
        parents = model.parents
        for i in range(robot_geoms):
            for j in range(i + 1, robot_geoms):
                a, b = joint[i], joint[j]
                if a != b and parents[max(a, b)] != min(a, b):
                    geometry.addCollisionPair(pin.CollisionPair(i, j))
            for k in range(robot_geoms, geometry.ngeoms):
                geometry.addCollisionPair(pin.CollisionPair(i, k))
        self.data, self.gdata = model.createData(), pin.GeometryData(geometry)
        self.names = [g.name for g in geometry.geometryObjects]

    def touching(self, q: np.ndarray) -> str:
        """'' if no pair touches at `q`, else which pair does."""
        if not self.geometry.collisionPairs:
            return ""
        if pin.computeCollisions(self.model, self.data, self.geometry, self.gdata, q, True):
            for p, r in zip(self.geometry.collisionPairs, self.gdata.collisionResults):
                if r.isCollision():
                    return f"{self.names[p.first]} touches {self.names[p.second]}"
        return ""

    def first(self, configurations: np.ndarray) -> tuple[int, str]:
        """The first configuration at which a pair touches and which pair, or (-1, '')."""
        for n, q in enumerate(configurations):
            hit = self.touching(q)
            if hit:
                return n, hit
        return -1, ""


def first_collision(robot: RobotModel, solutions: np.ndarray, obstacles: list[np.ndarray],
                    sizes: list[tuple[float, float, float]]) -> str:
    """'' if no pair touches at any solution, else which pair touches at which point."""
    n, hit = Collider(robot, obstacles, sizes).first(solutions)
    return f"{hit} at point {n}" if hit else ""

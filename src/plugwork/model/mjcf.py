"""Body tree φ -> MJCF, written directly (the URDF import drops fixed bodies, actuators,
armature and velocity limits; see the project's design notes).

Bodies and frames keep their URDF names (frames become sites), each actuated joint gets a
motor with the catalog's torque limit, and damping, friction loss and armature come from
the catalog. Robot geoms collide with the environment (contype 2 / conaffinity 1) but not
with each other; visual geoms never collide. For MuJoCo's viewer the file brings a light,
a floor to stand on (drawn only: it collides with nothing, so the plant is the same with
or without it) and a `home` keyframe.

Written with ElementTree rather than MuJoCo's MjSpec: discovery writes this file, and
importing MuJoCo would double a `plugwork discover`'s cold start. Tests compile it in MuJoCo.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from ..catalog.schema import Geometry
from ..spatial import quat_wxyz, transform
from .bodies import BodyTree
from .urdf import GENERATED
from .xml import document, element

ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1


def _placement(T) -> dict:
    return {"pos": T[:3, 3], "quat": quat_wxyz(T[:3, :3])}


def _geom(body: ET.Element, g: Geometry, collision: bool, meshes: dict) -> None:
    s = g.shape
    if s.box is not None:
        shape = {"type": "box", "size": [d / 2 for d in s.box]}
    elif s.cylinder is not None:
        shape = {"type": "cylinder", "size": [s.cylinder[0], s.cylinder[1] / 2]}
    elif s.sphere is not None:
        shape = {"type": "sphere", "size": [s.sphere]}
    else:
        shape = {"type": "mesh", "mesh": meshes.setdefault((s.mesh, tuple(s.scale)), f"mesh{len(meshes)}")}
    if collision:
        flags = {"contype": "2", "conaffinity": "1", "group": "3", "rgba": "0.5 0.5 0.5 0.3"}
    else:
        flags = {"contype": "0", "conaffinity": "0", "group": "1", "rgba": g.rgba}
    element(body, "geom", **shape, **_placement(transform(g.origin.xyz, g.origin.rpy)), **flags)


def write_mjcf(tree: BodyTree, name: str = "plugwork", timestep: float = 0.001) -> str:
    """The MJCF text of φ (`timestep`: the simulation's step)."""
    children: dict[str, list] = {}
    for e in tree.edges:
        children.setdefault(e.parent, []).append(e)
    frames: dict[str, list] = {}
    for f in tree.frames:
        frames.setdefault(f.parent, []).append(f)
    bodies = {b.name: b for b in tree.bodies}
    meshes: dict = {}
    order: list[float] = []  # the joints' home positions in MuJoCo's qpos order (as written)

    mujoco = element(None, "mujoco", model=name)
    element(mujoco, "compiler", angle="radian", inertiafromgeom="false", balanceinertia="false", boundmass="0",
            boundinertia="0")
    element(mujoco, "option", timestep=timestep, integrator="implicitfast")
    visual = element(mujoco, "visual")
    element(visual, "headlight", ambient="0.3 0.3 0.3", diffuse="0.5 0.5 0.5", specular="0 0 0")
    asset = element(mujoco, "asset")
    element(asset, "texture", name="floor_grid", type="2d", builtin="checker", rgb1="0.82 0.84 0.86",
            rgb2="0.7 0.72 0.75", width="256", height="256")
    element(asset, "material", name="floor_grid", texture="floor_grid", texrepeat="10 10", reflectance="0.05")
    world = element(mujoco, "worldbody")
    element(world, "light", name="key_light", pos="1 -1 3", dir="-0.3 0.3 -1", directional="true", diffuse="0.6 0.6 0.6")
    element(world, "geom", name="floor", type="plane", size="3 3 0.05", material="floor_grid", contype="0",
            conaffinity="0", group="0")

    # depth-first with an explicit stack (no recursion on the depth of the tree)
    stack: list = [(world, tree.root, {"pos": (0.0, 0.0, 0.0)}, None)]
    while stack:
        parent, body_name, placement, edge = stack.pop()
        b = bodies[body_name]
        I = b.inertia
        body = element(parent, "body", name=b.name, **placement)
        element(body, "inertial", pos=b.com, mass=b.mass,
                fullinertia=[I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])
        if edge is not None and edge.joint is not None:
            j = edge.joint
            element(body, "joint", name=edge.name, type="hinge" if j.type == "revolute" else "slide", axis="0 0 1",
                    limited="true", range=[j.limits.lower, j.limits.upper], damping=j.friction.viscous,
                    frictionloss=j.friction.coulomb, armature=j.armature,
                    # a gear at rest holds: friction loss as stiff as the step allows (MuJoCo's
                    # default, 0.02 s, lets a joint creep at millimetres a second below static friction)
                    solreffriction=[2 * timestep, 1])
            order.append(j.home)
        for g in b.visual:
            _geom(body, g, False, meshes)
        for g in b.collision:
            _geom(body, g, True, meshes)
        for f in frames.get(body_name, []):
            element(body, "site", name=f.name, **_placement(f.pose), size="0.006", rgba="1 0.2 0.2 1")
        for child in reversed(children.get(body_name, [])):
            stack.append((body, child.child, _placement(child.origin), child))
    for (path, scale), n in meshes.items():
        element(asset, "mesh", name=n, file=path, scale=scale)

    actuators = element(mujoco, "actuator")
    for e in tree.actuated:
        element(actuators, "motor", name=e.name, joint=e.name, ctrllimited="true",
                ctrlrange=[-e.joint.limits.effort, e.joint.limits.effort])
    if order:
        element(element(mujoco, "keyframe"), "key", name="home", qpos=order)
    return document(mujoco, GENERATED)

"""Body tree φ -> MJCF, written directly (the URDF import drops fixed bodies, actuators,
armature and velocity limits; see the project's design notes).

Bodies and frames keep their URDF names (frames become sites), each actuated joint gets a
motor with the catalog's torque limit, a gripper whose catalog entry gives its fingers gets
them (two slide joints, each on a force-limited position loop: the module's own drive), and
damping, friction loss and armature come from the catalog. Robot geoms collide with the environment (contype 2 / conaffinity 1) but not
with each other; visual geoms never collide. For MuJoCo's viewer the file brings a light,
a floor to stand on (drawn only: it collides with nothing, so the plant is the same with
or without it) and a `home` keyframe.

Written with ElementTree rather than MuJoCo's MjSpec: discovery writes this file, and
importing MuJoCo would double a `plugwork discover`'s cold start. Tests compile it in MuJoCo.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from ..catalog.schema import Actuation, Geometry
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


#: a finger's position loop: its stiffness (N/m) and damping (N s/m); the force is bounded by
#: the catalog's grip force, which it reaches 10 mm short of its target at 40 N
FINGER_KP, FINGER_DAMPING = 4000.0, 25.0


def finger_joints(tool: str) -> tuple[str, str]:
    """The names of a gripper body's two finger joints (and their bodies and actuators)."""
    return f"{tool}_finger_l", f"{tool}_finger_r"


def _about_origin(mass: float, com: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    return inertia + mass * (com @ com * np.eye(3) - np.outer(com, com))


def _finger_places(a: Actuation) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each finger's place when open (in the tool's body) and its inertia about its centre."""
    f = a.fingers
    T = transform(f.origin.xyz, f.origin.rpy)
    x, thickness, length = f.size
    inertia = T[:3, :3] @ np.diag([thickness**2 + length**2, x**2 + length**2, x**2 + thickness**2]) @ T[:3, :3].T
    return [(T[:3, 3] + T[:3, :3] @ [0.0, side * (a.stroke / 2 + thickness / 2), 0.0], f.mass * inertia / 12)
            for side in (1.0, -1.0)]


def _without_fingers(b, a: Actuation) -> tuple[float, np.ndarray, np.ndarray]:
    """The gripper body's mass, CoM and inertia less its open fingers': with them, the body
    and its fingers are the model's rigid body exactly (the model knows no fingers)."""
    places = _finger_places(a)
    mass = b.mass - a.fingers.mass * len(places)
    first = b.mass * np.asarray(b.com) - sum(a.fingers.mass * p for p, _ in places)
    com = first / mass
    J = _about_origin(b.mass, np.asarray(b.com), b.inertia) - sum(_about_origin(a.fingers.mass, p, I) for p, I in places)
    return mass, com, J - mass * (com @ com * np.eye(3) - np.outer(com, com))


def _fingers(body: ET.Element, tool: str, a: Actuation, order: list[float], timestep: float) -> None:
    """Two fingers that close along the body's Y: each joint is how far its finger has
    moved in from open (0 open, stroke/2 closed), driven by a force-limited position loop."""
    f = a.fingers
    T = transform(f.origin.xyz, f.origin.rpy)
    x, thickness, length = f.size
    for side, name, (centre, inertia) in zip((1.0, -1.0), finger_joints(tool), _finger_places(a)):
        place = T.copy()
        place[:3, 3] = centre
        finger = element(body, "body", name=name, **_placement(place))
        element(finger, "inertial", pos="0 0 0", mass=f.mass,
                fullinertia=[inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]])
        element(finger, "joint", name=name, type="slide", axis=[0.0, -side, 0.0], limited="true", range=[0.0, a.stroke / 2],
                damping=FINGER_DAMPING)
        # pads: stiff contacts (a grip's squeeze is tens of N on a few grams of finger) with torsional friction
        element(finger, "geom", type="box", size=[x / 2, thickness / 2, length / 2], friction=[f.friction, 0.005, 0.0001],
                condim="4", solref=[4 * timestep, 1.0], solimp=[0.95, 0.99, 0.001], contype=str(ROBOT_CONTYPE),
                conaffinity=str(ROBOT_CONAFFINITY), rgba="0.25 0.25 0.27 1")
        order.append(0.0)


def write_mjcf(tree: BodyTree, name: str = "plugwork", timestep: float = 0.001) -> str:
    """The MJCF text of φ (`timestep`: the simulation's step)."""
    children: dict[str, list] = {}
    for e in tree.edges:
        children.setdefault(e.parent, []).append(e)
    frames: dict[str, list] = {}
    for f in tree.frames:
        frames.setdefault(f.parent, []).append(f)
    bodies = {b.name: b for b in tree.bodies}
    #: the tools whose fingers the simulation moves: their bodies give the fingers' mass
    grippers = {c.tool: c.actuation for c in tree.chains if c.actuation is not None and c.actuation.fingers is not None}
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
        body = element(parent, "body", name=b.name, **placement)
        fingers = grippers.get(body_name)
        mass, com, I = _without_fingers(b, fingers) if fingers else (b.mass, b.com, b.inertia)
        element(body, "inertial", pos=com, mass=mass, fullinertia=[I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])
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
        if fingers is not None:
            _fingers(body, body_name, fingers, order, timestep)
        for child in reversed(children.get(body_name, [])):
            stack.append((body, child.child, _placement(child.origin), child))
    for (path, scale), n in meshes.items():
        element(asset, "mesh", name=n, file=path, scale=scale)

    actuators = element(mujoco, "actuator")
    for e in tree.actuated:
        element(actuators, "motor", name=e.name, joint=e.name, ctrllimited="true",
                ctrlrange=[-e.joint.limits.effort, e.joint.limits.effort])
    for tool, a in grippers.items():
        for finger in finger_joints(tool):
            element(actuators, "position", name=finger, joint=finger, kp=FINGER_KP, ctrllimited="true",
                    ctrlrange=[0.0, a.stroke / 2], forcelimited="true", forcerange=[-a.force, a.force])
    if order:
        element(element(mujoco, "keyframe"), "key", name="home", qpos=order)
    return document(mujoco, GENERATED)

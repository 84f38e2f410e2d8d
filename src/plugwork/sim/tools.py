"""Tools in the simulated world: a gripper's fingers, driven as the module's own drive drives
them, and objects on the table for them to pick up.

A gripper's drive takes a width and moves each finger towards it at the catalog's speed,
pressing with at most the catalog's force (the MJCF's force-limited position loops); it
reports the width its fingers stand at, and that it holds something when they stopped
wider than it was told (bus.master.tool's `ToolReading`, as a tool on a bus reports). The
objects are free boxes; they and the table collide with each other and with the robot, the
robot not with the table.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..bus.master.tool import ToolReading, judged
from ..model.bodies import BodyTree
from ..model.mjcf import finger_joints

#: objects collide with the robot (conaffinity 1), with each other and with the table (bit 4)
OBJECT_CONTYPE, OBJECT_CONAFFINITY, TABLE_BIT = 5, 6, 4
#: fingers slower than this have stopped (m/s)
STOPPED_SPEED = 0.002


class SimObject(BaseModel):
    """A box on the table for a gripper to pick up (world frame; it rests where it is put)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field("object", pattern=r"^[A-Za-z][A-Za-z0-9_]*$")
    size: tuple[float, float, float] = Field((0.04, 0.04, 0.04), description="the box's sides (m)")
    position: tuple[float, float, float] = Field(description="its centre (m, world frame)")
    mass: float = Field(0.2, gt=0, le=100)
    friction: float = Field(1.0, gt=0, le=5)


def with_objects(spec: mujoco.MjSpec, objects: tuple[SimObject, ...]) -> None:
    """The objects as free bodies, and the table (the MJCF's floor) under them."""
    if not objects:
        return
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC  # a grasp holds by friction: no pyramid's creep
    floor = spec.geom("floor")
    floor.contype, floor.conaffinity = TABLE_BIT, TABLE_BIT
    for o in objects:
        a, b, c = o.size
        # the plant's compiler takes no inertia from geoms: the box's own
        body = spec.worldbody.add_body(name=o.name, pos=list(o.position), mass=o.mass, ipos=[0.0, 0.0, 0.0],
                                       inertia=[o.mass * (b * b + c * c) / 12, o.mass * (a * a + c * c) / 12,
                                                o.mass * (a * a + b * b) / 12])
        body.add_freejoint(name=o.name)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[s / 2 for s in o.size],
                      friction=[o.friction, 0.005, 0.0001], contype=OBJECT_CONTYPE, conaffinity=OBJECT_CONAFFINITY,
                      rgba=[0.2, 0.6, 0.3, 1.0])


class Grippers:
    """The grippers of one plant, by their units' serials: commanded, stepped, read."""

    def __init__(self, model: mujoco.MjModel, tree: BodyTree) -> None:
        self._tools = {}
        for c in tree.chains:
            a = c.actuation
            if a is None or a.fingers is None:
                continue
            names = finger_joints(c.tool)
            q = np.array([model.jnt_qposadr[model.joint(n).id] for n in names])
            v = np.array([model.jnt_dofadr[model.joint(n).id] for n in names])
            act = np.array([model.actuator(n).id for n in names])
            self._tools[c.tool_serial] = _Gripper(a.stroke, a.speed, q, v, act, command=a.stroke)

    @property
    def serials(self) -> tuple[int, ...]:
        """The units that have fingers."""
        return tuple(self._tools)

    def command(self, serial: int, width: float) -> None:
        """Tell a gripper the width to go to (m, within its stroke)."""
        g = self._tools[serial]
        g.command = min(max(float(width), 0.0), g.stroke)

    def step(self, data: mujoco.MjData, dt: float) -> None:
        """Each finger's target one step nearer to its command, at the drive's speed."""
        for g in self._tools.values():
            g.target += float(np.clip(g.goal - g.target, -g.speed * dt, g.speed * dt))
            data.ctrl[g.act] = g.target

    def readings(self, data: mujoco.MjData) -> dict[int, ToolReading]:
        """What each gripper's drive reports now."""
        out = {}
        for serial, g in self._tools.items():
            width = g.stroke - float(data.qpos[g.q].sum())
            stopped = float(np.abs(data.qvel[g.v]).max()) < STOPPED_SPEED and g.target == g.goal
            out[serial] = judged(width, g.command, stopped)
        return out


@dataclass
class _Gripper:
    stroke: float
    speed: float
    q: np.ndarray  # the fingers' qpos addresses
    v: np.ndarray
    act: np.ndarray
    command: float  # the width it was told (m)
    target: float = 0.0  # each finger's position target (m in from open)

    @property
    def goal(self) -> float:
        """How far each finger goes in from open for the width it was told."""
        return (self.stroke - self.command) / 2

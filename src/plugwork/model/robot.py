"""The discovered robot: every stage's output kept together, plus its dynamics."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np

from ..assembly import Assembly
from ..bus.backends import read_assembly
from ..bus.snapshot import BusSnapshot
from ..catalog import Catalog, Identifier, ModuleTree, group_modules
from ..catalog.schema import Friction
from ..catalog.units import UnitParameters
from ..topology import NetworkTree, reconstruct
from .bodies import BodyTree, Chain, build_body_tree
from .dynamics import Dynamics
from .identified import apply_units
from .naming import name_modules
from .native import build_model
from .srdf import write_srdf
from .urdf import write_urdf

if TYPE_CHECKING:
    from .geometry import CollisionShapes


@dataclass(frozen=True)
class JointInfo:
    """One actuated joint as the controller and the robot API need it: the catalog's limits,
    rotor and friction (or the unit's identified friction), in the order of q."""

    name: str
    kind: str
    lower: float
    upper: float
    velocity: float
    acceleration: float
    effort: float
    home: float
    armature: float
    viscous: float
    coulomb: float
    serial: int  # the joint module's unit serial
    friction_identified: bool = False  # viscous and coulomb were identified on this unit (not the catalog's)
    friction: Friction = Friction()  # the whole law (viscous and coulomb above, and the terms identification added)
    torque_gain: float = 1.0  # what its drive gives per N m it is told (identified on the unit; else 1)


def _gain(unit) -> float:
    return unit.actuator.gain if unit is not None and unit.actuator is not None else 1.0


@dataclass(frozen=True)
class RobotModel:
    """Everything the pipeline made of one bus reading: χ, the module tree, φ, the dynamics and
    the joints; the files are written from it on demand (`files`)."""

    name: str
    network: NetworkTree
    modules: ModuleTree
    bodies: BodyTree
    dynamics: Dynamics
    joints: tuple[JointInfo, ...]  # in the order of q
    identified: tuple[int, ...] = ()  # serials of the units whose identified parameters the model uses

    def __reduce__(self):
        # pinocchio's geometry data does not pickle: a copy is built again from the body tree
        # (what a service in another process than the loop plans with, once per model version)
        return (_rebuilt, (self.name, self.network, self.modules, self.bodies, self.joints, self.identified))

    @cached_property
    def urdf(self) -> str:
        """Written when first asked for (the dynamics are built without it): on a hot-plug,
        after control has resumed."""
        return write_urdf(self.bodies, self.name)

    @cached_property
    def srdf(self) -> str:
        """With the sampled collision matrix (model.collisions)."""
        return write_srdf(self.bodies, self.name, self.disabled_collisions())

    def disabled_collisions(self, pace: Callable[[], None] | None = None, samples: int | None = None) -> list:
        """The collision matrix, made once per model: sampled the first time a configuration
        is seen (1–2 s for the examples), then read from the cache. `pace`: see
        collisions.collision_matrix; `samples` (default collisions.SAMPLES; 0: adjacent only)."""
        if "_collisions" not in self.__dict__:
            from .collisions import SAMPLES, collision_matrix

            self.__dict__["_collisions"] = collision_matrix(self.bodies, self.q_home, pace=pace,
                                                            samples=SAMPLES if samples is None else samples)
        return self.__dict__["_collisions"]

    @cached_property
    def collision_shapes(self) -> "CollisionShapes":
        """The collision shapes and the pairs a controller watches (model.geometry): built
        by the rebuild, off the loop, so that binding the controller stays cheap."""
        from .geometry import collision_shapes

        return collision_shapes(self.bodies, self.dynamics.model, self.dynamics.data, self.q_home)

    @property
    def dof(self) -> int:
        """Degrees of freedom: actuated joints."""
        return len(self.joints)

    @property
    def chains(self) -> tuple[Chain, ...]:
        """One chain per leaf module (a tool or an open output), named A, B, … by branch."""
        return self.bodies.chains

    @property
    def mass(self) -> float:
        """Every body's mass (kg), the base's included."""
        return float(sum(b.mass for b in self.bodies.bodies))

    @property
    def q_home(self) -> np.ndarray:
        """The catalog's home position of every joint (the SRDF's `home` state)."""
        return np.array([j.home for j in self.joints])

    def summary(self) -> str:
        """A few lines for a person: modules by slave, chains, identified units."""
        names = name_modules(self.modules).module
        n_slaves = len(self.network.nodes)
        lines = [
            f"{self.name}: {len(self.modules.modules)} modules on {n_slaves} slaves, {self.dof} DOF, "
            f"{len(self.chains)} chain(s), mass {self.mass:.2f} kg"
        ]
        for c in self.chains:
            tool = f", tool {c.tool_kind}" if c.tool_kind else ""
            lines.append(f"  chain {c.name}: {self.bodies.root} -> {c.tip}, {len(c.joints)} joint(s){tool}")
        for m in self.modules.modules:
            where = "master" if m.parent is None else f"{names[m.parent]}.{m.connector}"
            slaves = ",".join(str(s) for s in m.slaves)
            mark = "  (identified parameters)" if m.serial in self.identified else ""
            lines.append(f"  slave {slaves:<6} {names[m.index]:<8} {m.description.name:<18} on {where}  serial {m.serial}{mark}")
        return "\n".join(lines)

    #: the files discovery writes, by name
    FILE_NAMES = ("robot.urdf", "robot.srdf", "robot.mjcf.xml", "network.json")

    def file(self, name: str) -> str:
        """One of the files discovery writes (the SRDF's collision matrix takes a while to
        sample; the others do not)."""
        from .mjcf import write_mjcf

        if name == "robot.urdf":
            return self.urdf
        if name == "robot.srdf":
            return self.srdf
        if name == "robot.mjcf.xml":
            return write_mjcf(self.bodies, self.name)
        if name == "network.json":
            return json.dumps(self.network_json(), indent=2) + "\n"
        raise KeyError(f"no file {name!r}; files: {', '.join(self.FILE_NAMES)}")

    def files(self, ros2_plugin: str | None = None) -> dict[str, str]:
        """Everything discovery writes, by file name. With `ros2_plugin` (a ros2_control
        hardware plugin) the URDF carries a `<ros2_control>` block naming it, and MoveIt's
        joint_limits.yaml comes along."""
        out = {name: self.file(name) for name in self.FILE_NAMES}
        if ros2_plugin is not None:
            from .ros2 import joint_limits_yaml, ros2_control

            out["robot.urdf"] = write_urdf(self.bodies, self.name, ros2_control(self.bodies, self.name, ros2_plugin))
            out["joint_limits.yaml"] = joint_limits_yaml(self.bodies)
        return out

    def network_json(self) -> dict:
        """χ with module identities: what the bus said and what each slave turned out to be;
        and every joint (in the order of q) with the serial of the unit it is, so that a
        joint's name is never silently taken for another physical module."""
        names = name_modules(self.modules).module
        owner = {pos: (m, k) for m in self.modules.modules for k, pos in enumerate(m.slaves)}
        by_serial = {m.serial: m for m in self.modules.modules}
        slaves = []
        for n in self.network.nodes:
            m, k = owner[n.position]
            s = n.slave
            slaves.append(
                {
                    "position": n.position,
                    "parent": n.parent,
                    "parent_port": n.parent_port,
                    "open_ports": list(n.open_ports),
                    "vendor_id": s.vendor_id,
                    "product_code": s.product_code,
                    "identifier": Identifier.from_product_code(s.product_code).model_dump(),
                    "revision": s.revision,
                    "serial": s.serial,
                    "module": names[m.index],
                    "module_type": m.description.name,
                    "esc": k,
                    "connector": m.connector if k == 0 else None,
                    "identified": m.serial in self.identified,
                }
            )
        joints = [{"name": j.name, "serial": j.serial, "module": names[by_serial[j.serial].index],
                   "module_type": by_serial[j.serial].description.name, "identified": j.serial in self.identified}
                  for j in self.joints]
        return {"robot": self.name, "slaves": slaves, "joints": joints}


def _rebuilt(name: str, network: NetworkTree, modules: ModuleTree, bodies: BodyTree, joints: tuple[JointInfo, ...],
             identified: tuple[int, ...]) -> RobotModel:
    """A RobotModel from its pickled parts: the dynamics built again from the body tree."""
    dynamics = Dynamics(build_model(bodies, name))
    dynamics.model.armature = np.array([j.armature for j in joints])
    return RobotModel(name, network, modules, bodies, dynamics, joints, identified)


def build_robot(
    snapshot: BusSnapshot, catalog: Catalog, *, mounts: dict[int, float] | None = None, name: str = "plugwork",
    units: Mapping[int, UnitParameters] | None = None, joint_names: str = "depth",
) -> RobotModel:
    """The whole pure part of the pipeline: snapshot -> χ -> modules -> φ -> dynamics (files on demand).
    `joint_names`: "depth" (A_m2_joint: chain and depth, stable when a module is swapped for
    another of its kind) or "serial" (joint_1003: follows the physical unit wherever it goes)."""
    network = reconstruct(snapshot)
    return model_robot(network, group_modules(network, catalog, mounts), name, units=units, joint_names=joint_names)


def assembled_robot(assembly: Assembly, catalog: Catalog, name: str | None = None) -> RobotModel:
    """The robot discovery builds from an assembly file's virtual bus, with its mount
    rotations (which the file knows and a bus cannot show); named after the assembly."""
    reading = read_assembly(assembly, catalog)
    return build_robot(reading.snapshot, catalog, mounts=reading.mounts, name=name or assembly.name)


def model_robot(network: NetworkTree, modules: ModuleTree, name: str = "plugwork",
                before_native: Callable[[], None] | None = None,
                units: Mapping[int, UnitParameters] | None = None, joint_names: str = "depth") -> RobotModel:
    """Modules -> φ -> Pinocchio (the second half of build_robot); the files follow on demand.
    `units`: identified parameters by unit serial; a record is used only on a module of the
    type it was identified on. `before_native` is called just before Pinocchio builds the
    model and its Data, native calls that hold the interpreter (~0.3 ms for 5 DOF, seconds
    for hundreds): a worker beside a control loop waits there for a quiet moment."""
    bodies = build_body_tree(modules, joint_names)
    identified: tuple[int, ...] = ()
    if units:
        mine = {m.serial: m.description.identifier.product_code for m in modules.modules}
        usable = {s: u for s, u in units.items() if mine.get(s) == u.product_code}
        bodies, identified = apply_units(bodies, usable)
    if before_native is not None:
        before_native()
    dynamics = Dynamics(build_model(bodies, name))
    by_name = {e.name: e for e in bodies.actuated}
    joints = []
    for jname in dynamics.joint_names:
        edge = by_name[jname]
        j, lim = edge.joint, edge.joint.limits
        joints.append(
            JointInfo(jname, j.type, lim.lower, lim.upper, lim.velocity, lim.acceleration, lim.effort, j.home,
                      j.armature, j.friction.viscous, j.friction.coulomb, edge.serial,
                      edge.serial in identified and units[edge.serial].friction is not None, j.friction,
                      _gain(units.get(edge.serial) if edge.serial in identified else None))
        )
    # as the URDF has no rotor inertia, neither has its model: the catalog's reflected rotor inertia
    dynamics.model.armature = np.array([j.armature for j in joints])
    return RobotModel(name, network, modules, bodies, dynamics, tuple(joints), identified)

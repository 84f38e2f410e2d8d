"""Module tree -> body tree φ by the frame convention.

A joint module becomes a proximal and a distal body joined by its actuated joint (the
distal body frame is the joint frame); every other module is one body; mated connectors
coincide up to Ω about their common Z, so a mount is a fixed joint at
T(parent body -> connector) · Rz(Ω). Each chain gets a tip frame ``ee_<chain>``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..catalog import ModuleTree
from ..catalog.schema import Actuation, Geometry, Joint, Pose
from ..spatial import Transform, rot_z, transform
from ..limits import check_depth, check_dof
from .naming import name_modules


@dataclass(frozen=True)
class Body:
    """One rigid body of φ: inertial data in its frame, its shapes, and the unit it belongs to."""

    name: str
    module: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray  # about the CoM, body axes
    visual: tuple[Geometry, ...]
    collision: tuple[Geometry, ...]
    serial: int = 0  # the unit (SII serial) the body belongs to: its identified parameters follow it
    part: str = ""  # the body's name in its module's description (proximal, distal, ...)


@dataclass(frozen=True)
class Edge:
    """A joint of φ: fixed (a mount) or actuated, with its frame in the parent body."""

    name: str
    kind: str  # fixed | revolute | prismatic
    parent: str
    child: str
    origin: Transform  # child frame in the parent body frame (joint frame for a moving edge)
    joint: Joint | None = None  # catalog data of an actuated edge
    serial: int = 0  # the unit (SII serial) the edge belongs to: identifies a joint across reconfigurations


@dataclass(frozen=True)
class Frame:
    """A massless named frame (TCP, chain tip): a URDF link on a fixed joint."""

    name: str
    parent: str
    pose: Transform


@dataclass(frozen=True)
class Chain:
    """Base to tip: the joints and bodies of one branch, and its tool."""

    name: str  # "A"
    tip: str  # "ee_A"
    joints: tuple[str, ...]  # actuated joints base -> tip
    bodies: tuple[str, ...]  # bodies base -> tip
    tool: str | None  # end-effector body, if the chain ends in one
    tool_kind: str | None
    actuation: Actuation | None = None  # how the tool acts, if it does (a gripper)
    tool_serial: int = 0  # the end effector's unit serial (what a backend actuates)


@dataclass(frozen=True)
class BodyTree:
    """φ: bodies, edges (parents first), named frames and chains."""

    bodies: tuple[Body, ...]
    edges: tuple[Edge, ...]  # parents before children
    frames: tuple[Frame, ...]
    chains: tuple[Chain, ...]

    @property
    def actuated(self) -> tuple[Edge, ...]:
        """The actuated edges, in tree order."""
        return tuple(e for e in self.edges if e.kind != "fixed")

    @property
    def root(self) -> str:
        """The base body's name."""
        return self.bodies[0].name


def _pose(p: Pose) -> Transform:
    return transform(p.xyz, p.rpy)


JOINT_NAMES = ("depth", "serial")


def build_body_tree(tree: ModuleTree, joint_names: str = "depth") -> BodyTree:
    """`joint_names`: "depth" names a joint by its module's place (A_m2_joint), "serial" by
    its unit (joint_1003)."""
    if joint_names not in JOINT_NAMES:
        raise ValueError(f"joint names {joint_names!r}: one of {', '.join(JOINT_NAMES)}")
    names = name_modules(tree)
    bodies: list[Body] = []
    edges: list[Edge] = []
    body_name: dict[tuple[int, str], str] = {}
    for m in tree.modules:
        d = m.description
        mname = names.module[m.index]
        for b in d.bodies:
            full = "base_link" if (m.parent is None and len(d.bodies) == 1) else f"{mname}_{b.name}"
            body_name[(m.index, b.name)] = full
            bodies.append(
                Body(full, mname, b.mass, np.asarray(b.com, float), b.inertia.matrix(), tuple(b.visual),
                     tuple(b.collision), m.serial, b.name)
            )
        root_body = body_name[(m.index, d.joint.parent if d.joint else d.bodies[0].name)]
        if m.parent is not None:
            parent = tree.modules[m.parent]
            pd = parent.description
            conn = pd.connector(m.connector)
            origin = _pose(conn.pose) @ rot_z(m.omega) if m.omega else _pose(conn.pose)
            edges.append(
                Edge(f"{mname}_mount", "fixed", body_name[(parent.index, pd.body_of(conn))], root_body, origin, None, m.serial)
            )
        if d.joint is not None:
            j = d.joint
            edges.append(
                Edge(f"{mname}_joint" if joint_names == "depth" else f"joint_{m.serial}", j.type, body_name[(m.index, j.parent)], body_name[(m.index, j.child)],
                     _pose(j.origin), j, m.serial)
            )
    depth = {bodies[0].name: 0}
    for e in edges:  # parents before children
        depth[e.child] = depth[e.parent] + 1
        check_depth(depth[e.child], e.child)
    check_dof(sum(e.kind != "fixed" for e in edges))
    frames, chains = _chains(tree, names.prefix, body_name, edges)
    return BodyTree(tuple(bodies), tuple(edges), tuple(frames), tuple(chains))


def _chains(tree: ModuleTree, prefix, body_name, edges) -> tuple[list[Frame], list[Chain]]:
    parent_edge = {e.child: e for e in edges}
    frames: list[Frame] = []
    chains: list[Chain] = []
    has_children = {m.parent for m in tree.modules}
    leaves = [m for m in tree.modules if m.index not in has_children and m.parent is not None]
    for leaf in sorted(leaves, key=lambda m: prefix[m.index]):
        d = leaf.description
        name = prefix[leaf.index]
        tip = f"ee_{name}"
        if d.tcp is not None:
            body = body_name[(leaf.index, d.tcp.body or d.bodies[0].name)]
            pose = _pose(d.tcp.pose)
        else:
            conn = d.outputs[0]
            body = body_name[(leaf.index, d.body_of(conn))]
            pose = _pose(conn.pose)
        frames.append(Frame(tip, body, pose))
        path = [body]
        while path[-1] in parent_edge:
            path.append(parent_edge[path[-1]].parent)
        path.reverse()
        joints = tuple(parent_edge[b].name for b in path[1:] if parent_edge[b].kind != "fixed")
        tool = body if d.identifier.type == "end_effector" else None
        chains.append(Chain(name, tip, joints, tuple(path), tool, d.kind if tool else None,
                            d.actuation if tool else None, leaf.serial if tool else 0))
    return frames, chains

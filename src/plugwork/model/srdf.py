"""Body tree φ -> SRDF: a group per chain, a group with every chain, end-effectors, the
home state, the collision matrix (model.collisions: adjacent, default, always and never
colliding pairs, with MoveIt's reasons), and each joint's rotor (the URDF has no place for
it): Pinocchio's `loadRotorParameters` reads it and sets the armature."""

from __future__ import annotations

from .bodies import BodyTree
from .collisions import Pair, adjacent_pairs
from .urdf import GENERATED
from .xml import document, element

ALL_GROUP = "robot"


def write_srdf(tree: BodyTree, name: str = "plugwork", disabled: list[Pair] | None = None) -> str:
    """`disabled`: the collision matrix (default: adjacent links only)."""
    robot = element(None, "robot", name=name)
    for c in tree.chains:
        element(element(robot, "group", name=f"chain_{c.name}"), "chain", base_link=tree.root, tip_link=c.tip)
    everything = element(robot, "group", name=ALL_GROUP)
    for c in tree.chains:
        element(everything, "group", name=f"chain_{c.name}")
    for c in tree.chains:
        if c.tool is not None:
            element(element(robot, "group", name=f"tool_{c.name}"), "link", name=c.tool)
    home = element(robot, "group_state", name="home", group=ALL_GROUP)
    for e in tree.actuated:
        element(home, "joint", name=e.name, value=e.joint.home)
    parent_of = {e.child: e.parent for e in tree.edges}
    for c in tree.chains:
        if c.tool is not None:
            element(robot, "end_effector", name=f"ee_{c.name}", parent_link=parent_of.get(c.tool, tree.root),
                    group=f"tool_{c.name}", parent_group=f"chain_{c.name}")
    for link1, link2, reason in (adjacent_pairs(tree) if disabled is None else disabled):
        element(robot, "disable_collisions", link1=link1, link2=link2, reason=reason)
    rotors = element(robot, "rotor_params")
    for e in tree.actuated:  # Pinocchio's names: mass is the rotor's inertia (kg m²)
        element(rotors, "joint", name=e.name, mass=e.joint.rotor_inertia, gear_ratio=e.joint.gear_ratio)
    return document(robot, GENERATED)

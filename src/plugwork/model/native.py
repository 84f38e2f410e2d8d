"""Body tree φ -> Pinocchio model, built directly with Pinocchio's model-building API.

Writing the URDF and parsing it back cost two thirds of a model build; this builds the same
model without the text. "The same" is what Pinocchio's URDF parser makes of the written
file: the root link's inertia on the universe, a link behind a fixed joint merged into its
parent joint's body (its inertia on the fixed joint's frame), a `JOINT` and a `BODY` frame
per moving joint, and children visited depth first in the order of their joint names (the
parser's joint map is sorted by name). tests/test_native_model.py holds the two equal.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pinocchio as pin

from .bodies import Body, BodyTree

_BODY, _FIXED = pin.FrameType.BODY, pin.FrameType.FIXED_JOINT
_JOINTS = {"revolute": pin.JointModelRZ, "prismatic": pin.JointModelPZ}  # every catalog joint moves about its Z


def _inertia(b: Body) -> pin.Inertia:
    return pin.Inertia(b.mass, np.asarray(b.com, float), np.asarray(b.inertia, float))


def build_model(tree: BodyTree, name: str = "plugwork") -> pin.Model:
    """The Pinocchio model of φ, equal to `pin.buildModelFromXML(write_urdf(tree, name))`."""
    inertia = {b.name: _inertia(b) for b in tree.bodies}
    children: dict[str, list] = defaultdict(list)  # parent link -> [(URDF joint name, child link, origin, edge)]
    for e in tree.edges:
        children[e.parent].append((e.name, e.child, e.origin, e))
    for f in tree.frames:
        children[f.parent].append((f"{f.name}_fixed", f.name, f.pose, None))

    model = pin.Model()
    model.name = name
    root = tree.root
    base = model.addFrame(pin.Frame(root, 0, 0, pin.SE3.Identity(), _BODY, inertia[root]))  # onto the universe
    todo = [(c, 0, pin.SE3.Identity(), base) for c in _ordered(children[root])]
    while todo:  # depth first: a child's subtree is built before its next sibling
        (jname, child, origin, edge), joint, placement, frame = todo.pop()
        here = placement * pin.SE3(np.asarray(origin, float))
        Y = inertia.get(child, pin.Inertia.Zero())
        if edge is None or edge.kind == "fixed":
            fixed = model.addFrame(pin.Frame(jname, joint, frame, here, _FIXED, Y))  # and adds Y to `joint`
            below = (joint, here, model.addBodyFrame(child, joint, here, fixed))
        else:
            lim, coulomb, one = edge.joint.limits, edge.joint.friction.coulomb, np.ones(1)
            jid = model.addJoint(
                joint, _JOINTS[edge.kind](), here, jname,
                -lim.effort * one, lim.effort * one, -lim.velocity * one, lim.velocity * one,
                lim.lower * one, lim.upper * one, -coulomb * one, coulomb * one, edge.joint.friction.viscous * one,
            )
            model.appendBodyToJoint(jid, Y, pin.SE3.Identity())
            jframe = model.addJointFrame(jid, frame)
            below = (jid, pin.SE3.Identity(), model.addBodyFrame(child, jid, pin.SE3.Identity(), jframe))
        todo.extend((c, *below) for c in _ordered(children[child]))
    return model


def _ordered(children: list) -> list:
    """Reversed name order, so that popping from the end visits them in name order."""
    return sorted(children, key=lambda c: c[0], reverse=True)

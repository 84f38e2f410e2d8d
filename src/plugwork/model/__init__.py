"""Model stage: body tree φ, URDF/SRDF writers and the Pinocchio dynamics façade."""

from .bodies import Body, BodyTree, Chain, Edge, Frame, build_body_tree
from .dynamics import Dynamics
from .robot import JointInfo, RobotModel, assembled_robot, build_robot, model_robot
from .srdf import write_srdf
from .urdf import write_urdf

__all__ = [
    "Body", "BodyTree", "Chain", "Dynamics", "Edge", "Frame", "JointInfo", "RobotModel",
    "assembled_robot", "build_body_tree", "build_robot", "model_robot", "write_srdf", "write_urdf",
]

"""The robot API a runtime exposes: generated from the current model, nothing per robot."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.robot import RobotModel


@dataclass(frozen=True)
class ChainInfo:
    """One chain as the robot API shows it: its name, tip frame, joints and tool."""

    name: str
    tip: str
    joints: tuple[str, ...]
    tool: str | None  # semantic kind of the end-effector (pen, gripper, ...)


class RobotAPI:
    """Joint names, chains, end-effectors, limits and the latest state of the current robot."""

    def __init__(self, robot: RobotModel, state: np.ndarray | None = None) -> None:
        """`state`: where q, v and tau live (3 x dof, rows in that order; default: arrays of its own)."""
        self.dof = robot.dof
        self.joints = tuple(j.name for j in robot.joints)
        self.limits = {j.name: {"lower": j.lower, "upper": j.upper, "velocity": j.velocity,
                                "acceleration": j.acceleration, "effort": j.effort} for j in robot.joints}
        self.chains = tuple(ChainInfo(c.name, c.tip, c.joints, c.tool_kind) for c in robot.chains)
        self.end_effectors = {c.tip: c.tool_kind for c in robot.chains if c.tool_kind}
        self.q, self.v, self.tau = np.zeros((3, self.dof)) if state is None else state

    def state(self) -> dict[str, dict[str, float]]:
        """The joints now: position, velocity, torque."""
        return {n: {"q": float(q), "v": float(v), "tau": float(t)} for n, q, v, t in zip(self.joints, self.q, self.v, self.tau)}

    def describe(self) -> dict:
        """The robot as plain data: chains, joints, limits."""
        return {
            "dof": self.dof,
            "joints": list(self.joints),
            "limits": self.limits,
            "chains": [{"name": c.name, "tip": c.tip, "joints": list(c.joints), "tool": c.tool} for c in self.chains],
            "end_effectors": self.end_effectors,
        }

"""Which tip a request means: teaching, drawing and the hand act on one chain of the robot."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .modes import Refused

if TYPE_CHECKING:
    from ..model import RobotModel


def chain_tip(robot: "RobotModel", frame: str | None) -> str:
    """`frame` if a chain of `robot` ends there, the first chain's tip if None; refused (422)
    naming the robot's tips otherwise."""
    tips = [c.tip for c in robot.chains]
    if not tips:
        raise Refused("this robot has no chain with a tip to teach, draw or guide", 409)
    if frame is None:
        return tips[0]
    if frame not in tips:
        raise Refused(f"frame: {frame!r} is not a chain tip of this robot; its tips: {', '.join(tips)}", 422)
    return frame

"""The end of a move: references that creep on until the robot is where the move was to bring it.

A compliant arm stops short of its goal where its stiffness times the error no longer beats
the joints' Coulomb friction: a few millimetres at 2500 N/m, a few degrees of tilt at 20 N
m/rad. After a move's profile each task frame's reference is therefore offset from the
goal by the integral of what is left (position, and the orientation the task holds: only
the tilt of Z when its twist is free), an integral action outside the controller:
- bounded (anti-windup), and nothing added within a dead band;
- nothing added while a frame is pushed far off (a hand, an obstacle): compliance, not a fight;
- an offset that carried its frame past the goal (the joint broke away) fades within
  PASSED_S, so that it does not carry it on (the stick-slip limit cycle of integral
  action against friction).
The offsets stay until the next move; the move is settled when every frame is within the
band and the robot rests, or after SETTLE_S.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from ..control import Controller

#: each offset grows at this rate (1/s) times its frame's error, up to REACH (m) and REACH_ANGLE (rad)
RATE, REACH, REACH_ANGLE = 4.0, 0.015, 0.15
#: the dead band (m, rad), and beyond PUSHED (m, rad) a frame is pushed, not held back
SETTLED, SETTLED_ANGLE, PUSHED, PUSHED_ANGLE = 3e-4, 2e-3, 0.01, 0.2
#: an offset that carried its frame past the goal fades with this time constant (s)
PASSED_S = 0.05
#: settled: every frame within the band and every joint slower than this (rad/s), or after SETTLE_S
STILL, SETTLE_S = 2e-3, 3.0


@dataclass
class Goal:
    """One task frame's goal and its reference's offsets from it."""

    frame: str
    frame_id: int
    position: np.ndarray
    rotation: np.ndarray
    free_twist: bool  # only the tilt of the frame's Z is held
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    turn: np.ndarray = field(default_factory=lambda: np.zeros(3))  # axis-angle, base axes


@dataclass
class Settle:
    """A move's settling, from `start` (loop time, s)."""

    start: float
    goals: list[Goal]
    done: bool = False

    @property
    def spent(self) -> bool:
        """Whether some frame's offset is at its bound (what is left is no friction's doing)."""
        return any(np.linalg.norm(g.offset) >= REACH * (1 - 1e-6) or np.linalg.norm(g.turn) >= REACH_ANGLE * (1 - 1e-6)
                   for g in self.goals)

    def step(self, ctl: "Controller", model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, t: float,
             period: float) -> None:
        """One cycle: each frame's reference moved to its goal plus its offsets."""
        pin.framesForwardKinematics(model, data, q)
        close = True
        fade = np.exp(-period / PASSED_S)
        for g in self.goals:
            oMf = data.oMf[g.frame_id]
            error = g.position - oMf.translation
            tilt = _angle_error(g.rotation, oMf.rotation, g.free_twist)
            off, angle = float(np.linalg.norm(error)), float(np.linalg.norm(tilt))
            close &= off <= SETTLED and angle <= SETTLED_ANGLE
            g.offset = _grown(g.offset, error, off, SETTLED, PUSHED, REACH, RATE * period, fade)
            g.turn = _grown(g.turn, tilt, angle, SETTLED_ANGLE, PUSHED_ANGLE, REACH_ANGLE, RATE * period, fade)
            ctl.track(g.frame, g.position + g.offset, np.zeros(3), np.zeros(3), pin.exp3(g.turn) @ g.rotation,
                      np.zeros(3), np.zeros(3))
        still = np.abs(v).max(initial=0.0) <= STILL
        self.done = self.done or (close and still) or t - self.start >= SETTLE_S


def goals_of(ctl: "Controller", model: pin.Model, data: pin.Data, q: np.ndarray | None = None) -> list[Goal]:
    """Every Cartesian task frame's goal: its reference as it is, or its pose at `q`."""
    if q is not None:
        pin.framesForwardKinematics(model, data, q)
    out = []
    for task in ctl.cartesian_tasks:
        pose = data.oMf[task.frame_id].homogeneous if q is not None else ctl.reference(task.frame).pose
        out.append(Goal(task.frame, task.frame_id, pose[:3, 3].copy(), pose[:3, :3].copy(), task.free_twist))
    return out


def _angle_error(goal: np.ndarray, now: np.ndarray, free_twist: bool) -> np.ndarray:
    """The rotation (axis-angle, base axes) that turns `now` to `goal`; with a free twist,
    the one that tilts the Z axis there."""
    if not free_twist:
        return pin.log3(goal @ now.T)
    z, zg = now[:, 2], goal[:, 2]
    axis = np.cross(z, zg)
    s = float(np.linalg.norm(axis))
    return np.zeros(3) if s < 1e-12 else axis / s * float(np.arctan2(s, z @ zg))


def _grown(offset: np.ndarray, error: np.ndarray, size: float, band: float, pushed: float, reach: float,
           rate: float, fade: float) -> np.ndarray:
    """The offset after a cycle: faded if it carried its frame past the goal, grown by the
    error outside the dead band (and short of a push), bounded."""
    if offset @ error < 0:
        offset = offset * fade
    if band < size < pushed:
        offset = offset + rate * error
    norm = float(np.linalg.norm(offset))
    return offset if norm <= reach else offset * (reach / norm)

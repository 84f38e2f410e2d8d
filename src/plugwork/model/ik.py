"""Inverse kinematics for reachability: a frame's position plus the direction of its Z
axis (a pen held normal to a sheet, twist free), by damped least squares on Pinocchio."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import PlugworkError
from .robot import RobotModel

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class IkResult:
    """A solution: joints, whether both tolerances were met, and the remaining errors."""

    q: np.ndarray
    ok: bool
    position_error: float  # m
    axis_error: float  # rad between the frame's Z and the wanted direction


class AxisIk:
    """Solve p(q) = p_d and z(q) = z_d within the joint limits (kept `margin` inside)."""

    def __init__(self, robot: RobotModel, frame: str, *, margin: float = 0.02, damping: float = 1e-3) -> None:
        self.model = robot.dynamics.model
        self.data = self.model.createData()
        self.frame_id = robot.dynamics.frame_id(frame)
        self.lower = np.array([j.lower for j in robot.joints]) + margin
        self.upper = np.array([j.upper for j in robot.joints]) - margin
        self.damping = damping

    def solve(self, q0: np.ndarray, position: np.ndarray, axis: np.ndarray | None, *, iterations: int = 200,
              position_tol: float = 1e-3, axis_tol: float = 1e-2) -> IkResult:
        """`axis` None: the position alone (the axis is left free and reported as 0)."""
        q = np.clip(np.array(q0, dtype=float), self.lower, self.upper)
        free_axis = axis is None
        axis = np.zeros(3) if free_axis else np.asarray(axis, float) / np.linalg.norm(axis)
        model, data, fid = self.model, self.data, self.frame_id
        for _ in range(iterations):
            pin.framesForwardKinematics(model, data, q)
            M = data.oMf[fid]
            z = M.rotation[:, 2]
            r_pos = position - M.translation
            r_ang = np.cross(z, axis)  # rotation (world) that turns z towards the wanted axis
            ang = 0.0 if free_axis else float(np.arctan2(np.linalg.norm(r_ang), z @ axis))
            if np.linalg.norm(r_pos) < position_tol and ang < axis_tol:
                return IkResult(q, True, float(np.linalg.norm(r_pos)), ang)
            J = pin.computeFrameJacobian(model, data, q, fid, _LWA)
            Jp = J[:3]
            Jp_pinv = Jp.T @ np.linalg.inv(Jp @ Jp.T + self.damping * np.eye(3))
            dq = Jp_pinv @ r_pos
            if not free_axis:
                # the axis in the null space of the position: where both cannot be met (a
                # pitch-only arm on a slightly tilted sheet) the tip stays put and the axis leans
                P = np.eye(3) - np.outer(z, z)  # twist about the frame's own Z is free
                N = np.eye(len(q)) - np.linalg.pinv(Jp, rcond=1e-6) @ Jp  # an exact projector
                Ja = P @ J[3:]
                JaN = Ja @ N
                dq = dq + JaN.T @ np.linalg.solve(JaN @ JaN.T + self.damping * np.eye(3), P @ r_ang - Ja @ dq)
            step = np.linalg.norm(dq)
            if step > 0.3:
                dq *= 0.3 / step
            q = np.clip(q + dq, self.lower, self.upper)
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        z = M.rotation[:, 2]
        ang = 0.0 if free_axis else float(np.arccos(np.clip(z @ axis, -1, 1)))
        return IkResult(q, False, float(np.linalg.norm(position - M.translation)), ang)


def check_line(robot: RobotModel, frame: str, start: np.ndarray, goal: np.ndarray, axis: np.ndarray | None,
               step: float = 0.02, q0: np.ndarray | None = None, start_axis: np.ndarray | None = None) -> None:
    """Follow a straight move of `frame` with inverse kinematics before anything moves (a
    point every `step` metres): the position within 1 mm (and, with `axis`, the frame's Z
    within 2 degrees of it, turning from `start_axis` on the way when given, as the move
    does), within the joint limits. Raises PlugworkError naming the target, and the first
    point of the way out of reach when that is not the target itself."""
    ik = AxisIk(robot, frame, margin=0.0)
    q = robot.q_home if q0 is None else q0
    samples = int(np.clip(np.ceil(np.linalg.norm(goal - start) / step), 1, 200))
    mm = lambda p: "(" + ", ".join(f"{1e3 * x:.0f}" for x in p) + ") mm"  # noqa: E731
    for s in np.linspace(0.0, 1.0, samples + 1)[1:]:
        point = start + s * (goal - start)
        a = axis if axis is None or start_axis is None or s == 1.0 else _slerp(start_axis, axis, s)
        r = ik.solve(q, point, a, axis_tol=np.radians(2.0))
        if not r.ok:
            where = "" if s == 1.0 else f": the way there passes {mm(point)}, which is out of reach"
            raise PlugworkError(
                f"the {robot.dof}-DOF robot cannot move {frame} to {mm(goal)} (base frame)"
                + (f" with its axis along ({', '.join(f'{x:.2f}' for x in axis)})" if axis is not None else "")
                + f"{where} (closest {r.position_error * 1e3:.0f} mm away"
                + (f", tool axis off by {np.degrees(r.axis_error):.0f} deg" if axis is not None else "")
                + "); nothing was moved"
            )
        q = r.q


def _slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """The unit vector a fraction `s` of the way from `a` to `b` on the great circle."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    angle = float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
    if angle < 1e-9 or angle > np.pi - 1e-6:  # the same, or opposite: no one great circle
        return b if s >= 0.5 else a
    return (np.sin((1 - s) * angle) * a + np.sin(s * angle) * b) / np.sin(angle)
